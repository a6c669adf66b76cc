"""`CpsbenchVectorEnv`: many envs of one plant, stepped in Rust across threads."""

from __future__ import annotations

import os
from os import PathLike
from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from . import _native, _options
from .env import action_space, check_seed, metadata, observation_space


class CpsbenchVectorEnv(VectorEnv):
    """``num_envs`` copies of a cpsbench plant as one Gymnasium ``VectorEnv``.

    Every ``step`` crosses into Rust once and steps all sub-envs there, on
    ``threads`` worker threads with the GIL released. Results of a seeded vector
    env do not depend on ``threads``: each sub-env owns its random streams.

    Autoreset is Gymnasium's ``NEXT_STEP`` (``metadata["autoreset_mode"]``): after
    a sub-env's episode ends, the next ``step`` ignores its action and returns its
    reset observation with reward 0 and both flags ``False``.

    Seeding: ``reset(seed=s)`` gives sub-env ``i`` the run seed ``s + i``
    (a list gives one seed per sub-env), so its episodes are those of
    ``cpsbench rollout --seed s+i``; ``reset()`` continues each run.

    ``infos`` has ``state`` (true states, ``[num_envs, state_dim]`` float64) and
    ``applied_action`` (after actuator faults), each with its ``_key`` mask.

    Options are those of :class:`cpsbench.CpsbenchEnv` (``backend``, ``horizon``,
    noise and faults); ``record`` is not available on a vector env.
    """

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(
        self,
        plant: str | PathLike = "cartpole",
        num_envs: int = 1,
        backend: str = "rapier",
        *,
        threads: int | None = None,
        horizon: int | None = None,
        render_mode: str | None = None,
        **noise: Any,
    ) -> None:
        if render_mode is not None:
            raise ValueError(f"render_mode: cpsbench envs do not render ({render_mode!r})")
        if "record" in noise:
            raise TypeError("record: recordings are per env; use cpsbench.make(..., record=PATH)")
        num_envs = _options.whole("num_envs", num_envs, 1)
        threads = _options.whole("threads", (os.cpu_count() or 1) if threads is None else threads, 1)
        plant = str(plant)
        self.plant_info = _native.plant_info(plant)
        self._native = _native.NativeVecEnv(
            plant,
            backend,
            _options.noise_json(noise),
            num_envs,
            threads,
            _options.horizon(horizon),
        )
        self.num_envs = num_envs
        self.single_observation_space = observation_space(self._native.observation_bounds())
        self.single_action_space = action_space(self.plant_info)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, **metadata(self.plant_info, backend)}
        self.render_mode = None
        self._seeded = False

    @property
    def threads(self) -> int:
        """Worker threads stepping the sub-envs."""
        return self._native.threads()

    @property
    def shared_worlds(self) -> int:
        """How many groups of sub-envs (one group per thread) step their plants
        in one shared rapier world, paying the physics pipeline's fixed cost once
        per group instead of once per sub-env. Plants with contact bodies, model
        mismatch and the reference backend keep a world per sub-env. Sharing
        changes the speed only, never a result."""
        return self._native.shared_worlds()

    def _infos(self) -> dict[str, Any]:
        mask = np.ones(self.num_envs, dtype=np.bool_)
        return {
            "state": self._native.states(),
            "_state": mask,
            "applied_action": self._native.applied_actions(),
            "_applied_action": mask.copy(),
        }

    def reset(self, *, seed: int | list[int | None] | None = None, options: dict[str, Any] | None = None):
        """Resets every sub-env; see the class docs for the seeding rule."""
        if options:
            raise ValueError("options: the vector env's reset takes no options")
        if isinstance(seed, (list, tuple, np.ndarray)):
            if len(seed) != self.num_envs:
                raise ValueError(f"seed: expected {self.num_envs} seeds (one per sub-env), got {len(seed)}")
            super().reset(seed=None)
            seeds = [
                int(self.np_random.integers(0, 2**63)) if s is None else check_seed(s) for s in seed
            ]
        elif seed is not None:
            s = check_seed(seed)
            if s + self.num_envs - 1 > 2**64 - 1:
                raise ValueError(f"seed: {s} + num_envs - 1 exceeds 2**64 - 1")
            super().reset(seed=s)
            seeds = [s + i for i in range(self.num_envs)]
        elif not self._seeded:
            seeds = [int(x) for x in self.np_random.integers(0, 2**63, size=self.num_envs)]
        else:
            seeds = None
        obs = self._native.reset(seeds)
        self._seeded = True
        return obs, self._infos()

    def step(self, actions):
        """Steps every sub-env; returns ``(obs, rewards, terminations, truncations, infos)``."""
        if isinstance(self.single_action_space, spaces.Box):
            dims = self.single_action_space.shape[0]
            try:
                c = np.asarray(actions, dtype=np.float64)
            except (TypeError, ValueError):
                raise ValueError(f"actions: expected floats of shape ({self.num_envs}, {dims})") from None
            if c.shape == (self.num_envs,) and dims == 1:
                c = c.reshape(self.num_envs, 1)
            if c.shape != (self.num_envs, dims):
                raise ValueError(f"actions: expected shape ({self.num_envs}, {dims}), got {c.shape}")
            if np.isnan(c).any():
                raise ValueError("actions: NaN in the commands")
            obs, rewards, terminated, truncated = self._native.step_continuous(np.ascontiguousarray(c))
            return obs, rewards, terminated, truncated, self._infos()
        a = np.asarray(actions)
        if a.dtype.kind not in "iu":
            raise ValueError(f"actions: expected integers, got dtype {a.dtype}")
        a = a.reshape(-1) if a.shape == (self.num_envs, 1) else a
        if a.shape != (self.num_envs,):
            raise ValueError(f"actions: expected shape ({self.num_envs},), got {a.shape}")
        if a.dtype.kind == "u" and a.size and a.max() > np.iinfo(np.int64).max:
            raise ValueError("actions: value out of range")
        obs, rewards, terminated, truncated = self._native.step(np.ascontiguousarray(a, dtype=np.int64))
        return obs, rewards, terminated, truncated, self._infos()

    def close_extras(self, **kwargs: Any) -> None:
        """Nothing to release beyond the Rust object."""


def make_vec(
    plant: str | PathLike = "cartpole", num_envs: int = 1, backend: str = "rapier", **options: Any
) -> CpsbenchVectorEnv:
    """A vector env of ``num_envs`` copies of a plant (name or ``.toml`` path)."""
    return CpsbenchVectorEnv(plant, num_envs, backend, **options)
