"""Stable-Baselines3 on cpsbench's fast path: an SB3 ``VecEnv`` backed by the
Rust vector env (every step of every sub-env in one call, on worker threads,
with the GIL released).

>>> from stable_baselines3 import PPO
>>> from cpsbench.sb3 import make_vec_env
>>> venv = make_vec_env("cpsbench/CartPole-v1", n_envs=8, seed=0)
>>> model = PPO("MlpPolicy", venv).learn(2_000)

Needs the ``sb3`` extra (``pip install "cpsbench[sb3]"``); the rest of the
package never imports SB3.

The contract is SB3's: ``reset()`` returns observations only; ``step_wait()``
returns ``(obs, rewards, dones, infos)`` with ``dones = terminated | truncated``;
a sub-env whose episode ended is reset within the same step (Gymnasium's
``SAME_STEP``), its final observation in ``infos[i]["terminal_observation"]`` and
``infos[i]["TimeLimit.truncated"]`` true when the horizon (not a failure) ended it.
With ``render_mode="rgb_array"``, ``get_images()`` returns every sub-env's frame
and ``render()`` tiles them, so SB3's ``VecVideoRecorder`` records the fast path.
Every info also carries ``violated`` (a safety constraint broke: the cost signal
of safe RL) and ``diverged``. ``seed(s)`` gives sub-env ``i`` the run seed
``s + i``, as :class:`cpsbench.CpsbenchVectorEnv` does.
"""

from __future__ import annotations

from os import PathLike
from typing import Any, Sequence

import numpy as np
from gymnasium.vector import AutoresetMode

try:
    from stable_baselines3.common.vec_env import VecEnv, VecMonitor
except ImportError as e:  # pragma: no cover - exercised without the extra
    raise ImportError(
        'cpsbench.sb3 needs Stable-Baselines3: pip install "cpsbench[sb3]" (or stable-baselines3)'
    ) from e

from ._ids import plant_of
from .vector import CpsbenchVectorEnv

__all__ = ["CpsbenchSB3VecEnv", "make_vec_env", "plant_of"]


class CpsbenchSB3VecEnv(VecEnv):
    """``n_envs`` sub-envs of a cpsbench plant as an SB3 ``VecEnv`` (see the module docs).

    Options are those of :class:`cpsbench.CpsbenchVectorEnv` (``backend``,
    ``threads``, ``horizon``, noise and faults).
    """

    def __init__(self, plant: str | PathLike = "cartpole", n_envs: int = 1, **options: Any) -> None:
        if "autoreset_mode" in options:
            raise TypeError("autoreset_mode: SB3's VecEnv contract is SAME_STEP; it cannot be changed")
        self.venv = CpsbenchVectorEnv(plant_of(plant), n_envs, autoreset_mode=AutoresetMode.SAME_STEP, **options)
        self._actions: np.ndarray | None = None
        super().__init__(n_envs, self.venv.single_observation_space, self.venv.single_action_space)

    def reset(self) -> np.ndarray:
        seeds = list(self._seeds)
        seed = seeds if any(s is not None for s in seeds) else None
        obs, _ = self.venv.reset(seed=seed)
        self._reset_seeds()
        self._reset_options()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = actions

    def step_wait(self):
        if self._actions is None:
            raise RuntimeError("step_wait() without step_async(actions)")
        actions, self._actions = self._actions, None
        obs, rewards, terminated, truncated, info = self.venv.step(actions)
        dones = terminated | truncated
        infos = [
            {"violated": v, "diverged": d}
            for v, d in zip(info["violated"].tolist(), info["diverged"].tolist())
        ]
        if "final_obs" in info:
            for i in np.flatnonzero(dones):
                infos[i]["terminal_observation"] = info["final_obs"][i]
                infos[i]["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
        return obs, rewards.astype(np.float32), dones, infos

    def close(self) -> None:
        self.venv.close()

    # The sub-envs live in Rust: attributes are those every sub-env shares.
    def _shared(self) -> dict[str, Any]:
        return {
            "render_mode": self.venv.render_mode,
            "observation_space": self.observation_space,
            "action_space": self.action_space,
            "metadata": self.venv.metadata,
            "plant_info": self.venv.plant_info,
            "spec": None,
        }

    def get_attr(self, attr_name: str, indices: Any = None) -> list[Any]:
        shared = self._shared()
        if attr_name not in shared:
            raise AttributeError(
                f"{attr_name}: the sub-envs of a cpsbench SB3 VecEnv are Rust objects; "
                f"their attributes are {sorted(shared)}"
            )
        return [shared[attr_name] for _ in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: Any = None) -> None:
        raise AttributeError(f"{attr_name}: the sub-envs of a cpsbench SB3 VecEnv cannot be changed")

    def env_method(self, method_name: str, *args: Any, indices: Any = None, **kwargs: Any) -> list[Any]:
        raise AttributeError(
            f"{method_name}: the sub-envs of a cpsbench SB3 VecEnv are Rust objects without "
            "Python methods; use cpsbench.make() for a single env"
        )

    def env_is_wrapped(self, wrapper_class: type, indices: Any = None) -> list[bool]:
        return [False for _ in self._get_indices(indices)]

    def get_images(self) -> Sequence[np.ndarray | None]:
        if self.venv.render_mode is None:
            return [None for _ in range(self.num_envs)]
        return self.venv.frames()

    @property
    def threads(self) -> int:
        """Worker threads stepping the sub-envs."""
        return self.venv.threads


def make_vec_env(
    env_id: str | PathLike = "cpsbench/CartPole-v1",
    n_envs: int = 1,
    seed: int | None = None,
    *,
    monitor: bool = True,
    **options: Any,
) -> VecEnv:
    """An SB3 ``VecEnv`` of ``n_envs`` sub-envs on the Rust vector env, like SB3's
    own ``make_vec_env`` (a Gymnasium id, a plant name or a plant ``.toml`` path).

    ``seed`` seeds sub-env ``i`` with ``seed + i`` at the first reset. With
    ``monitor`` (default), the env is wrapped in SB3's ``VecMonitor`` so episode
    returns and lengths reach SB3's logger (``rollout/ep_rew_mean``), as
    ``Monitor`` does for SB3's own ``make_vec_env``.
    """
    venv: VecEnv = CpsbenchSB3VecEnv(env_id, n_envs, **options)
    if seed is not None:
        venv.seed(seed)
    return VecMonitor(venv) if monitor else venv
