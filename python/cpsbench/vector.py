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
from .env import (
    RENDER_MODES,
    RENDER_SIZE,
    InvalidAction,
    action_space,
    check_render_size,
    check_seed,
    metadata,
    observation_space,
)


class CpsbenchVectorEnv(VectorEnv):
    """``num_envs`` copies of a cpsbench plant as one Gymnasium ``VectorEnv``.

    Every ``step`` crosses into Rust once and steps all sub-envs there, on
    ``threads`` worker threads with the GIL released. Results of a seeded vector
    env do not depend on ``threads``: each sub-env owns its random streams.

    Autoreset (``autoreset_mode``, also in ``metadata["autoreset_mode"]``) is one of
    Gymnasium's three modes:

    - ``NEXT_STEP`` (default): after a sub-env's episode ends, the next ``step``
      ignores its action and returns its reset observation with reward 0 and both
      flags ``False``.
    - ``SAME_STEP``: the step that ends an episode returns the next episode's first
      observation; the final one is in ``infos["final_obs"]`` (and
      ``infos["final_info"]``), masked by ``infos["_final_obs"]``.
    - ``DISABLED``: nothing resets by itself; ``reset(options={"reset_mask": mask})``
      resets the sub-envs where ``mask`` is true (stepping an ended one is a
      ``RuntimeError``).

    Seeding: ``reset(seed=s)`` gives sub-env ``i`` the run seed ``s + i``
    (a list gives one seed per sub-env), so its episodes are those of
    ``cpsbench rollout --seed s+i``; ``reset()`` continues each run.

    ``infos`` has ``state`` (true states, ``[num_envs, state_dim]`` float64),
    ``applied_action`` (after actuator faults), ``violated`` (a safety constraint
    broke at the last step: the cost signal of safe RL), ``t`` (steps into the
    episode), ``episode_seed`` (uint64) and ``diverged`` (the state became
    non-finite or an observation left float32's range: that sub-env's episode
    terminated, and its observation is the last one that could be delivered),
    each with its ``_key`` mask, as a single env's info carries them.

    Rendering: ``render_mode="rgb_array"`` makes ``render()`` return a tuple of
    every sub-env's current frame, ``H × W × 3`` uint8 each (``render_size=(W, H)``,
    default 600 × 400), the frames a single env draws of the same state.

    Pickle and ``copy.deepcopy`` work: the copy replays each sub-env's current
    episode from its seed and continues exactly as the original would (it
    steps each sub-env in its own physics world: the same results, a little
    slower than shared worlds).

    Thread-safe: calls from several threads take turns (each call's results are
    its own); stepping runs with the GIL released.

    Options are those of :class:`cpsbench.CpsbenchEnv` (``backend``, ``horizon``,
    noise and faults); ``record`` is not available on a vector env.
    """

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": RENDER_MODES}

    def __init__(
        self,
        plant: str | PathLike = "cartpole",
        num_envs: int = 1,
        backend: str = "rapier",
        *,
        threads: int | None = None,
        horizon: int | None = None,
        max_episode_steps: int | None = None,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        render_mode: str | None = None,
        render_size: tuple[int, int] = RENDER_SIZE,
        **noise: Any,
    ) -> None:
        if render_mode is not None and render_mode not in RENDER_MODES:
            raise ValueError(
                f"render_mode: {render_mode!r} is not a render mode of cpsbench envs; "
                f"the modes are {RENDER_MODES} (or None)"
            )
        self._render_size = render_size if render_mode is None else check_render_size(render_size)
        self._renderer = None
        # gymnasium.make_vec passes the registered max_episode_steps: the horizon.
        if max_episode_steps is not None:
            max_episode_steps = _options.horizon(max_episode_steps)
            if horizon is not None and _options.horizon(horizon) != max_episode_steps:
                raise ValueError(
                    f"horizon={horizon} and max_episode_steps={max_episode_steps} disagree; give one"
                )
            horizon = max_episode_steps
        mode = _autoreset_mode(autoreset_mode)
        if "record" in noise:
            raise TypeError("record: recordings are per env; use cpsbench.make(..., record=PATH)")
        num_envs = _options.whole("num_envs", num_envs, 1, _native.MAX_NUM_ENVS)
        threads = min(os.cpu_count() or 1, _native.MAX_THREADS) if threads is None else threads
        threads = _options.whole("threads", threads, 1, _native.MAX_THREADS)
        backend = _options.backend(backend)
        plant = str(plant)
        self.plant_info = _native.plant_info(plant)
        # What the native batch is made of; a pickle rebuilds it from these.
        self._native_args = (plant, backend, _options.noise_json(noise), num_envs, threads, _options.horizon(horizon))
        self._native = _native.NativeVecEnv(*self._native_args)
        self.num_envs = num_envs
        self.single_observation_space = observation_space(self._native.observation_bounds())
        self.single_action_space = action_space(self.plant_info)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._native.set_autoreset(mode.name.lower())
        self.autoreset_mode = mode
        self.metadata = {"autoreset_mode": mode, **metadata(self.plant_info, backend, RENDER_MODES)}
        self.render_mode = render_mode
        self._plant, self._backend = plant, backend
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

    def _result(self, native: tuple) -> tuple:
        """``(obs, rewards, terminations, truncations, infos)`` from one native call."""
        (obs, rewards, terminated, truncated, diverged, states, applied,
         violated, t, seeds, final_obs, ended) = native
        mask = np.ones(self.num_envs, dtype=np.bool_)
        infos = {}
        for key, value in (("state", states), ("applied_action", applied), ("violated", violated),
                           ("t", t), ("episode_seed", seeds), ("diverged", diverged)):
            infos[key] = value
            infos["_" + key] = mask.copy()
        if ended.any():
            # SAME_STEP: the episodes that ended in this call, as Gymnasium's own
            # vector envs report them.
            final = np.full(self.num_envs, None, dtype=object)
            for i in np.flatnonzero(ended):
                final[i] = final_obs[i]
            infos["final_obs"] = final
            infos["_final_obs"] = ended
            infos["final_info"] = {"diverged": diverged.copy(), "_diverged": ended.copy()}
            infos["_final_info"] = ended.copy()
            # The flags and reward are the ended episode's; the new one's t is 0.
        return obs, rewards, terminated, truncated, infos

    def _check_open(self) -> None:
        if self.closed:
            raise RuntimeError("this vector env is closed; create a new one to run more episodes")

    def reset(self, *, seed: int | list[int | None] | None = None, options: dict[str, Any] | None = None):
        """Resets every sub-env; see the class docs for the seeding rule."""
        self._check_open()
        mask = None
        if options:
            unknown = set(options) - {"reset_mask"}
            if unknown:
                raise ValueError(f"options: unknown keys {sorted(unknown)}; the vector env's reset takes 'reset_mask'")
            mask = np.asarray(options["reset_mask"])
            if mask.dtype != np.bool_ or mask.shape != (self.num_envs,):
                raise ValueError(
                    f'options["reset_mask"]: expected {self.num_envs} booleans (one per sub-env), got {options["reset_mask"]!r}'
                )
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
        if mask is not None and self._seeded:
            if seeds is not None:
                seeds = [s if m else 0 for s, m in zip(seeds, mask)]
            obs, *_, infos = self._result(self._native.reset_some([bool(m) for m in mask], seeds))
        else:
            obs, *_, infos = self._result(self._native.reset(seeds))
        self._seeded = True
        return obs, infos

    def step(self, actions):
        """Steps every sub-env; returns ``(obs, rewards, terminations, truncations, infos)``.

        A bad action raises :class:`cpsbench.env.InvalidAction` (a ``ValueError``)
        and moves no sub-env.
        """
        self._check_open()
        if isinstance(self.single_action_space, spaces.Box):
            dims = self.single_action_space.shape[0]
            try:
                c = np.asarray(actions)
                if c.dtype.kind not in "iufO":
                    raise TypeError  # True is not a command, nor "1.0", nor 1+1j
                c = c.astype(np.float64)
            except (TypeError, ValueError, OverflowError):
                raise InvalidAction(f"actions: expected floats of shape ({self.num_envs}, {dims})") from None
            if c.shape == (self.num_envs,) and dims == 1:
                c = c.reshape(self.num_envs, 1)
            if c.shape != (self.num_envs, dims):
                raise InvalidAction(f"actions: expected shape ({self.num_envs}, {dims}), got {c.shape}")
            if np.isnan(c).any():
                raise InvalidAction(f"actions: NaN in the commands: {actions!r}")
            return self._result(self._native.step_continuous(np.ascontiguousarray(c)))
        a = np.asarray(actions)
        if a.dtype.kind not in "iu":
            raise InvalidAction(f"actions: expected integers, got dtype {a.dtype}")
        a = a.reshape(-1) if a.shape == (self.num_envs, 1) else a
        if a.shape != (self.num_envs,):
            raise InvalidAction(f"actions: expected shape ({self.num_envs},), got {a.shape}")
        n = self.single_action_space.n
        bad = np.flatnonzero((a < 0) | (a >= n))
        if bad.size:
            i = int(bad[0])
            raise InvalidAction(f"actions[{i}] = {a[i]} is out of range: this plant has {n} actions")
        return self._result(self._native.step(np.ascontiguousarray(a, dtype=np.int64)))

    def render(self) -> tuple[np.ndarray, ...] | None:
        """Every sub-env's current frame (``render_mode="rgb_array"``), or None
        without a render mode, as Gymnasium's vector envs do."""
        self._check_open()
        if self.render_mode is None:
            return None
        return tuple(self.frames())

    def frames(self, indices: list[int] | None = None) -> list[np.ndarray]:
        """The current frames of sub-envs ``indices`` (all by default), each
        ``H × W × 3`` uint8; needs ``render_mode="rgb_array"``."""
        if self.render_mode is None:
            raise RuntimeError("frames(): make the vector env with render_mode='rgb_array'")
        if self._renderer is None:
            w, h = self._render_size
            self._renderer = _native.NativeRenderer(self._plant, self._backend, w, h)
        return self._renderer.draw_vec(self._native, None if indices is None else [int(i) for i in indices])

    def __getstate__(self) -> dict[str, Any]:
        state = {k: v for k, v in self.__dict__.items() if k not in ("_native", "_renderer")}
        state["_snapshot"] = self._native.snapshot()
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        # Each sub-env's episode so far is replayed from its seed in Rust, so
        # the copy continues exactly as the original (every stream included).
        snapshot = state.pop("_snapshot")
        self.__dict__.update(state)
        self._renderer = None
        self._native = _native.NativeVecEnv.restore(*self._native_args, snapshot)

    def close_extras(self, **kwargs: Any) -> None:
        """Nothing to release beyond the Rust object."""


def _autoreset_mode(mode: Any) -> AutoresetMode:
    """An ``AutoresetMode`` (or its name, any case) as the vector env takes it."""
    if isinstance(mode, AutoresetMode):
        return mode
    if isinstance(mode, str):
        for m in AutoresetMode:
            if mode.lower() in (m.value.lower(), m.name.lower()):
                return m
    raise ValueError(
        f"autoreset_mode: expected gymnasium.vector.AutoresetMode.NEXT_STEP, SAME_STEP or DISABLED, got {mode!r}"
    )


def make_vec(
    plant: str | PathLike = "cartpole", num_envs: int = 1, backend: str = "rapier", **options: Any
) -> CpsbenchVectorEnv:
    """A vector env of ``num_envs`` copies of a plant (name or ``.toml`` path)."""
    return CpsbenchVectorEnv(plant, num_envs, backend, **options)
