"""`CpsbenchEnv`: a cpsbench plant as a Gymnasium environment."""

from __future__ import annotations

import os
import threading
from os import PathLike
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from . import _native, _options

#: Largest seed the Rust side takes (seeds are u64; Gymnasium's are non-negative ints).
MAX_SEED = 2**64 - 1


class InvalidAction(gym.error.InvalidAction, ValueError):
    """A bad action (wrong type or shape, NaN, out of range) for an env or a
    vector env: one class for both, a Gymnasium ``InvalidAction`` and a ``ValueError``."""


def record_path(record: Any) -> str | None:
    """Checks the `record` option: a path (str or os.PathLike) or None."""
    if record is None:
        return None
    if isinstance(record, bool) or not isinstance(record, (str, PathLike)):
        raise TypeError(f"record: expected a file path (str or os.PathLike), got {record!r}")
    return os.fspath(record)


def observation_space(bounds: list[tuple[float, float]]) -> spaces.Box:
    """A float32 `Box` from per-dimension `[low, high]` pairs.

    Unbounded dimensions get float32's largest magnitude, as Gymnasium's own
    classic-control envs write them (an infinite bound makes ``check_env`` warn).
    """
    big = np.finfo(np.float32).max
    b = np.clip(np.asarray(bounds, dtype=np.float64).reshape(-1, 2), -big, big)
    return spaces.Box(
        low=b[:, 0].astype(np.float32), high=b[:, 1].astype(np.float32), dtype=np.float32
    )


def action_space(plant_info: dict[str, Any]) -> spaces.Space:
    """``Discrete(n)``, or for a continuous plant ``Box(low, high)`` (float32,
    one dimension per actuator), as Gymnasium's continuous environments declare it."""
    box = plant_info["action_box"]
    if box is None:
        return spaces.Discrete(len(plant_info["action_names"]))
    low, high = box
    return spaces.Box(np.array(low, dtype=np.float32), np.array(high, dtype=np.float32), dtype=np.float32)


def continuous_command(action: Any, space: spaces.Box) -> list[float]:
    """A continuous action as floats for the native env: shape (dims,) (or a
    scalar on a one-actuator plant), no NaN. Values outside the box are clipped
    by the env, as Gymnasium's continuous environments clip them."""
    try:
        a = np.asarray(action)
        if a.dtype.kind not in "iufO":
            raise TypeError  # True is not a torque, nor "1.0", nor 1+1j
        a = a.astype(np.float64)
    except (TypeError, ValueError, OverflowError):
        raise InvalidAction(f"action must be {space.shape[0]} float(s), got {action!r}") from None
    if a.shape == () and space.shape == (1,):
        a = a.reshape(1)
    if a.shape != space.shape:
        raise InvalidAction(f"action must have shape {space.shape}, got {a.shape}: {action!r}")
    if np.isnan(a).any():
        raise InvalidAction(f"action contains NaN: {action!r}")
    return [float(x) for x in a]


def check_seed(seed: Any) -> int:
    """A seed as cpsbench takes it: a whole number in [0, 2**64)."""
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or not 0 <= seed <= MAX_SEED:
        raise ValueError(f"seed: expected a whole number in [0, 2**64), got {seed!r}")
    return int(seed)


def reset_state(state: Any, names: list[str]) -> list[float]:
    """``options["state"]``: one finite number per state dimension, in the user's words."""
    what = f'options["state"]: expected {len(names)} numbers ({", ".join(names)})'
    try:
        x = np.asarray(state)
        # Only numbers: NumPy would turn None into NaN and keep strings and
        # integers too large for any float as objects.
        if x.dtype.kind not in "iuf":
            raise TypeError
        x = x.astype(np.float64)
    except (TypeError, ValueError, OverflowError):
        raise ValueError(f"{what}, got {state!r}") from None
    if x.ndim != 1:
        raise ValueError(f"{what} in a flat list, got an array of shape {x.shape}")
    return [float(v) for v in x]


def metadata(plant_info: dict[str, Any], backend: str) -> dict[str, Any]:
    """The ``metadata`` dict of a cpsbench env or vector env."""
    return {
        "render_modes": [],
        "render_fps": 1.0 / plant_info["dt"],
        "plant": plant_info["name"],
        "backend": backend,
    }


class CpsbenchEnv(gym.Env):
    """A cpsbench plant (rapier2d rigid bodies, or its closed-form reference) with
    the paper's process noise w_t and measurement noise v_t, plus CPS faults.

    Args:
        plant: a built-in plant name (``"cartpole"``) or a path to a plant ``.toml`` file.
        backend: ``"rapier"`` (default) or ``"reference"`` (closed-form, where the plant has one).
        horizon: steps before truncation (default: the plant file's horizon).
        record: a path; every episode is written to this Rerun ``.rrd`` file on ``close()``
            (the same recording ``cpsbench rollout --record`` writes).
        sigma, process_noise, obs_noise, sensor_delay, quantization, sensor_dropout,
        actuator_dropout, dropout_fallback, actuator_saturation: noise and faults, as the
            command line's flags (``cpsbench rollout --help``).

    Seeding: ``reset(seed=s)`` starts a run whose episode ``e`` is ``cpsbench rollout
    --seed s`` episode ``e``; ``reset()`` continues the run; the first ``reset()`` without
    any seed draws ``s`` from ``np_random`` (OS entropy), as Gymnasium does.

    ``info`` carries ``state`` (the true, noise-free x_t, float64), ``applied_action``
    (after actuator faults), ``levels`` (actuator levels applied), ``t`` and ``diverged``.

    Threads: an env may be used from any thread; calls on one env take turns.
    Divergence: a step whose state becomes non-finite or whose observation leaves
    float32's range terminates with ``info["diverged"]`` (see :meth:`step`).

    Actions: ``Discrete(n)``, or on a continuous plant (``pendulum-continuous``,
    ``Pendulum-v1``, …) ``Box(low, high)`` float32 with one command per actuator,
    clipped to the box; ``info["levels"]`` shows what was applied.
    """

    metadata = {"render_modes": []}

    def __init__(
        self,
        plant: str | PathLike = "cartpole",
        backend: str = "rapier",
        *,
        horizon: int | None = None,
        record: str | PathLike | None = None,
        render_mode: str | None = None,
        **noise: Any,
    ) -> None:
        if render_mode is not None:
            raise ValueError(f"render_mode: cpsbench envs do not render ({render_mode!r}); use record=")
        plant = str(plant)
        backend = _options.backend(backend)
        self._lock = threading.Lock()
        self._closed = False
        self.plant_info = _native.plant_info(plant)
        self._native = _native.NativeEnv(
            plant,
            backend,
            _options.noise_json(noise),
            _options.horizon(horizon),
            record_path(record),
        )
        self.observation_space = observation_space(self._native.observation_bounds())
        self.action_space = action_space(self.plant_info)
        self.metadata = metadata(self.plant_info, backend)
        self.render_mode = None
        self._run_seed: int | None = None
        self._episodes = 0
        self._running = False

    @property
    def horizon(self) -> int:
        """Steps before truncation."""
        return self._native.horizon()

    def _info(self, seed: int | None = None) -> dict[str, Any]:
        state, applied, levels, t, violated = self._native.info()
        info = {
            "state": state,
            "applied_action": applied,
            "levels": levels,
            "t": t,
            "violated": violated,
        }
        if seed is not None:
            info["episode_seed"] = seed
        return info

    def _check_open(self) -> None:
        if self._closed:
            raise RuntimeError(
                "this env is closed (close() wrote its recording, if it had one); "
                "create a new env to run more episodes"
            )

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        """Starts an episode. ``options={"state": x0}`` starts from the given true state.

        A reset whose first observation float32 cannot carry (a noise or fault
        option far too large) raises ``RuntimeError``: that episode diverged
        before its first step.
        """
        # One call at a time per env: threads that share an env take turns,
        # and each call's info is its own.
        with self._lock:
            return self._reset(seed, options)

    def _reset(self, seed: int | None, options: dict[str, Any] | None):
        self._check_open()
        if seed is not None:
            seed = check_seed(seed)
        state = None
        if options:
            unknown = set(options) - {"state"}
            if unknown:
                raise ValueError(f"options: unknown keys {sorted(unknown)}; reset takes 'state'")
            state = reset_state(options["state"], self.plant_info["state_names"])
        super().reset(seed=seed)
        if seed is not None:
            self._run_seed, self._episodes = seed, 0
        elif self._run_seed is None:
            self._run_seed, self._episodes = int(self.np_random.integers(0, 2**63)), 0
        episode = _native.episode_seed(self._run_seed, self._episodes)
        self._episodes += 1
        self._running = False
        obs = self._native.reset(episode, state)
        self._running = True
        info = self._info(episode)
        info["diverged"] = False
        return obs, info

    def step(self, action):
        """Applies one action; returns ``(obs, reward, terminated, truncated, info)``.

        ``info["diverged"]`` is True (and the episode terminated) when the
        true state became non-finite or an observation left float32's range;
        the observation returned is then the last one that could be delivered.
        """
        with self._lock:
            return self._step(action)

    def _step(self, action):
        self._check_open()
        if not self._running:
            raise gym.error.ResetNeeded(
                "cpsbench: call reset() before step() (and again after the episode ended)"
            )
        if isinstance(self.action_space, spaces.Box):
            command = continuous_command(action, self.action_space)
            result = self._native.step_continuous(command)
        else:
            result = self._native.step(self._action_index(action))
        obs, reward, terminated, truncated, diverged = result
        if terminated or truncated:
            self._running = False
        info = self._info()
        info["diverged"] = diverged
        return obs, reward, terminated, truncated, info

    def _action_index(self, action: Any) -> int:
        """A discrete action as an index in range, or an `InvalidAction` naming it."""
        if isinstance(action, np.ndarray) and action.shape == ():
            action = action.item()
        n = self.action_space.n
        if isinstance(action, (bool, np.bool_)) or not isinstance(action, (int, np.integer)):
            raise InvalidAction(f"action must be an integer in 0..{n}, got {action!r}")
        if not 0 <= action < n:
            raise InvalidAction(f"action {action} is out of range: this plant has {n} actions (0..{n})")
        return int(action)

    def close(self) -> None:
        """Writes the recording, if one was asked for. Idempotent; after it,
        ``reset`` and ``step`` raise ``RuntimeError``."""
        native = getattr(self, "_native", None)
        lock = getattr(self, "_lock", None)
        if native is not None and lock is not None:
            with lock:
                self._closed = True
                self._running = False
                native.close()
        super().close()


def make(plant: str | PathLike = "cartpole", backend: str = "rapier", **options: Any) -> CpsbenchEnv:
    """A cpsbench env for a plant name or a path to a plant `.toml` file.

    Unlike ``gymnasium.make`` it adds no wrappers. ``options`` are those of
    :class:`CpsbenchEnv` (noise, faults, ``horizon``, ``record``).
    """
    return CpsbenchEnv(plant, backend, **options)
