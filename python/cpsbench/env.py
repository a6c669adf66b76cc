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

    Unbounded dimensions (and bounds past float32's range) are ``±inf``, as
    Gymnasium's own CartPole writes them.
    """
    big = float(np.finfo(np.float32).max)
    b = np.asarray(bounds, dtype=np.float64).reshape(-1, 2).copy()
    b[b >= big] = np.inf
    b[b <= -big] = -np.inf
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


#: Where Gymnasium's registry creates cpsbench envs from.
ENTRY_POINT = "cpsbench.env:CpsbenchEnv"

#: Render modes of an env: frames drawn in software (no display needed).
RENDER_MODES = ["rgb_array"]

#: Default frame size (width, height), as Gymnasium's classic-control envs draw.
RENDER_SIZE = (600, 400)


def check_render_size(size: Any) -> tuple[int, int]:
    """Checks the `render_size` option: (width, height) in pixels."""
    try:
        w, h = size
        if any(isinstance(v, bool) or not isinstance(v, (int, np.integer)) for v in (w, h)):
            raise TypeError
    except (TypeError, ValueError):
        raise TypeError(f"render_size: expected (width, height) in pixels, got {size!r}") from None
    for name, v in (("width", w), ("height", h)):
        if not 16 <= v <= _native.MAX_RENDER_SIDE:
            raise ValueError(
                f"render_size: the {name} must be between 16 and {_native.MAX_RENDER_SIDE} pixels, got {v}"
            )
    return int(w), int(h)


def metadata(plant_info: dict[str, Any], backend: str, render_modes: list[str] | None = None) -> dict[str, Any]:
    """The ``metadata`` dict of a cpsbench env or vector env."""
    return {
        "render_modes": list(render_modes or []),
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
    (after actuator faults: an index, or on a continuous plant the command applied),
    ``levels`` (actuator levels applied), ``t``, ``violated`` (a safety constraint broke:
    the cost signal of safe RL) and ``diverged``; a reset's info also has
    ``episode_seed`` (a ``numpy.uint64``, so Gymnasium's vector envs batch it).

    Rendering: ``render_mode="rgb_array"`` makes ``render()`` return the current
    frame, ``H × W × 3`` uint8 (``render_size=(W, H)``, default 600 × 400), drawn in
    software from the plant file's bodies and joints, with disturbance forces as arrows.

    Copies: an env pickles and deep-copies; the copy continues exactly as the
    original would (it replays the current episode from its seed). An env with
    ``record=`` cannot be copied (two envs would write one file).

    Threads: an env may be used from any thread; calls on one env take turns.
    Divergence: a step whose state becomes non-finite or whose observation leaves
    float32's range terminates with ``info["diverged"]`` (see :meth:`step`).

    Actions: ``Discrete(n)``, or on a continuous plant (``pendulum-continuous``,
    ``Pendulum-v1``, …) ``Box(low, high)`` float32 with one command per actuator,
    clipped to the box; ``info["levels"]`` shows what was applied.
    """

    metadata = {"render_modes": RENDER_MODES, "render_fps": 50}

    def __init__(
        self,
        plant: str | PathLike = "cartpole",
        backend: str = "rapier",
        *,
        horizon: int | None = None,
        record: str | PathLike | None = None,
        render_mode: str | None = None,
        render_size: tuple[int, int] = RENDER_SIZE,
        **noise: Any,
    ) -> None:
        if render_mode is not None and render_mode not in RENDER_MODES:
            raise ValueError(
                f"render_mode: {render_mode!r} is not a render mode of cpsbench envs; "
                f"expected one of {RENDER_MODES} or None (record= writes a Rerun recording)"
            )
        plant = str(plant)
        if os.path.isfile(plant):
            # A copy made elsewhere (another working folder) finds the same file.
            plant = os.path.abspath(plant)
        backend = _options.backend(backend)
        size = render_size if render_mode is None else check_render_size(render_size)
        self._lock = threading.Lock()
        self._closed = False
        self.plant_info = _native.plant_info(plant)
        record = record_path(record)
        self._ctor = {
            "plant": plant,
            "backend": backend,
            "noise_json": _options.noise_json(noise),
            "horizon": _options.horizon(horizon),
            "record": record,
            "render_mode": render_mode,
            "render_size": size,
        }
        self._open_native()
        self.observation_space = observation_space(self._native.observation_bounds())
        self.action_space = action_space(self.plant_info)
        self.metadata = metadata(self.plant_info, backend, RENDER_MODES)
        self.render_mode = render_mode
        self._run_seed: int | None = None
        self._episodes = 0
        self._running = False
        # The current episode as (seed, start state, actions): what a copy replays.
        self._episode_log: tuple[int, list[float] | None, list[Any]] | None = None

    def _open_native(self) -> None:
        c = self._ctor
        self._native = _native.NativeEnv(c["plant"], c["backend"], c["noise_json"], c["horizon"], c["record"])
        self._renderer = None

    def __getstate__(self) -> dict[str, Any]:
        if self._ctor["record"] is not None:
            raise TypeError(
                f"an env recording to {self._ctor['record']!r} cannot be pickled or copied "
                "(two envs would write one file); create the copy without record="
            )
        with self._lock:
            state = {k: v for k, v in self.__dict__.items() if k not in ("_native", "_lock", "_renderer")}
            state["_native_horizon"] = self._native.horizon()
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        horizon = state.pop("_native_horizon")
        self.__dict__.update(state)
        self._lock = threading.Lock()
        self._open_native()
        if self._closed:
            self._native.close()
            return
        self._native.set_horizon(horizon)
        if self._episode_log is not None:
            # Every stream of an episode derives from its seed: replaying its
            # actions reproduces the state, noise and fault streams exactly.
            seed, start, actions = self._episode_log
            self._native.reset(seed, start)
            continuous = isinstance(self.action_space, spaces.Box)
            for a in actions:
                if continuous:
                    self._native.step_continuous(a)
                else:
                    self._native.step(a)

    def render(self):
        """The current frame (``render_mode="rgb_array"``): ``H × W × 3`` uint8, RGB.

        Returns None (with Gymnasium's warning) when the env was made without a render mode.
        """
        if self.render_mode is None:
            gym.logger.warn(
                "render() was called without a render mode; make the env with render_mode='rgb_array'"
            )
            return None
        with self._lock:
            self._check_open()
            if self._renderer is None:
                w, h = self._ctor["render_size"]
                self._renderer = _native.NativeRenderer(self._ctor["plant"], self._ctor["backend"], w, h)
            return self._renderer.draw(self._native)

    @property
    def horizon(self) -> int:
        """Steps before the env truncates (made by ``gymnasium.make`` without
        ``horizon=``, its ``TimeLimit`` truncates instead, from the first reset on)."""
        return self._native.horizon()

    def _info(self, seed: int | None = None) -> dict[str, Any]:
        state, applied, levels, t, violated = self._native.info()
        info = {
            "state": state,
            "applied_action": levels.copy() if self.plant_info["action_box"] is not None else applied,
            "levels": levels,
            "t": t,
            "violated": violated,
        }
        if seed is not None:
            # uint64, not int: seeds reach 2**64 - 1, and Gymnasium's vector envs
            # batch a Python int into an int64 array.
            info["episode_seed"] = np.uint64(seed)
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
        self._sync_horizon()
        episode = _native.episode_seed(self._run_seed, self._episodes)
        self._episodes += 1
        self._running = False
        self._episode_log = None
        obs = self._native.reset(episode, state)
        self._episode_log = (episode, state, [])
        self._running = True
        info = self._info(episode)
        info["diverged"] = False
        return obs, info

    def _sync_horizon(self) -> None:
        """Through ``gymnasium.make``, a ``TimeLimit`` of ``spec.max_episode_steps``
        (the plant's horizon unless ``max_episode_steps=`` says otherwise) wraps the
        env: without an explicit ``horizon``, that limit governs, so
        ``make(id, max_episode_steps=1000)`` gives 1000-step episodes."""
        spec = getattr(self, "spec", None)
        if self._ctor["horizon"] is None and spec is not None and spec.entry_point == ENTRY_POINT:
            if self._native.horizon() != _native.MAX_HORIZON:
                self._native.set_horizon(_native.MAX_HORIZON)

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
            self._episode_log[2].append(command)
        else:
            index = self._action_index(action)
            result = self._native.step(index)
            self._episode_log[2].append(index)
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
            raise InvalidAction(f"action {action} is out of range: this plant has {n} actions (0 to {n - 1})")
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
