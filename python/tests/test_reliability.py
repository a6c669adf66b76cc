"""Bad input to the Python API gives a clean error in the user's words.

Clean means: an ``Exception`` (never an abort, a hang or pyo3's
``PanicException``), of the class the API documents, whose message names the
option and the value as the user passed it. It never quotes the JSON that
carries options to Rust (``at line 1 column 77``), Python's JSON encoder
(``not JSON serializable``, ``not JSON compliant``) or a command-line flag
(``--backend``).
"""

from __future__ import annotations

import re
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest

import cpsbench

#: Words that must never reach a Python user.
FOREIGN = re.compile(r"line \d+ column \d+|JSON|json|serializ|--[a-z]")


def clean(excinfo, match: str) -> str:
    msg = str(excinfo.value)
    assert re.search(match, msg), msg
    assert not FOREIGN.search(msg), f"foreign words in: {msg}"
    assert type(excinfo.value).__name__ != "PanicException"
    return msg


FAULT = {"kind": "sensor-bias", "value": 0.5}
IMPULSE = {"kind": "impulse", "body": "pole", "impulse": [1.0, 0.0], "at": 5}
SCALE = {"param": "bodies.pole.mass", "scale": 1.2}

#: (options, the words the error must contain): every one must be refused.
BAD_OPTIONS = [
    # integers too large for the field give its limit, not a bare OverflowError
    ({"horizon": 2**70}, r"horizon: must be at most 10000000, got 1180591620717411303424"),
    ({"horizon": np.int64(2**62)}, r"horizon: must be at most 10000000"),
    ({"sensor_delay": 2**70}, r"sensor_delay: must be at most 10000000"),
    ({"sensor_delay": -1}, r"sensor_delay: expected a whole number >= 0, got -1"),
    ({"sensor_delay": 2.5}, r"sensor_delay: expected a whole number"),
    ({"sigma": 10**400}, r"sigma: must be a finite number"),
    ({"sigma": np.float64("nan")}, r"sigma: must be a finite number, got nan"),
    ({"sigma": np.bool_(True)}, r"sigma: expected a number"),
    ({"obs_noise": [0.1, float("inf")]}, r"obs_noise\[1\]: must be a finite number, got inf"),
    ({"obs_noise": object()}, r"obs_noise: expected a number or a list"),
    ({"process_noise": "0.1"}, r"process_noise: expected a number or a list"),
    ({"quantization": [0.1, np.float32("nan")]}, r"quantization\[1\]: must be a finite number"),
    # fault tables: every field named by its path, JSON never quoted
    ({"faults": {**FAULT, "onset": -1}}, r"faults\[0\]\.onset: expected a whole number >= 0, got -1"),
    ({"faults": [FAULT, {**FAULT, "onset": 2**70}]}, r"faults\[1\]\.onset: must be at most"),
    ({"faults": {**FAULT, "duration": 1.5}}, r"faults\[0\]\.duration: expected a whole number"),
    ({"faults": {**FAULT, "value": float("nan")}}, r"faults\[0\]\.value: must be a finite number, got nan"),
    ({"faults": {**FAULT, "value": np.float32("inf")}}, r"faults\[0\]\.value: must be a finite number, got inf"),
    ({"faults": {**FAULT, "value": "big"}}, r"faults\[0\]\.value: expected a number, got 'big'"),
    ({"faults": {**FAULT, "probability": np.float64("nan")}}, r"faults\[0\]\.probability: must be a finite"),
    ({"faults": {**FAULT, "obs": 3}}, r"faults\[0\]\.obs: expected a string, got 3"),
    ({"faults": {**FAULT, "valeu": 1.0}}, r"faults\[0\]: unknown field `valeu`"),
    ({"faults": {**FAULT, "extra": None}}, r"faults\[0\]: unknown field `extra`"),
    ({"faults": {**FAULT, "extra": float("nan")}}, r"faults\[0\]\.extra: must be a finite number"),
    ({"faults": {**FAULT, "extra": 10**30}}, r"faults\[0\]\.extra: .* is too large"),
    ({"faults": {**FAULT, "extra": object()}}, r"faults\[0\]\.extra: expected a number, a string or a list"),
    ({"faults": {"kind": "sensor-delay", "steps": 2**64}}, r"faults\[0\]\.steps: must be at most"),
    ({"faults": {"kind": "sensor-delay", "steps": 10**7}}, r"faults\[0\].*delay"),
    ({"faults": {1: 2}}, r"faults\[0\]: keys must be strings"),
    ({"faults": "sensor-bias"}, r"faults: expected a dict or a list of dicts"),
    ({"faults": [{"kind": "sensor-bais"}]}, r"faults\[0\]: unknown variant `sensor-bais`"),
    # disturbances
    ({"disturbances": {**IMPULSE, "impulse": [1.0, 0.0, 0.0]}}, r"disturbances\[0\]\.impulse: expected two numbers"),
    ({"disturbances": {**IMPULSE, "impulse": [np.inf, 0.0]}}, r"disturbances\[0\]\.impulse\[0\]: must be a finite"),
    ({"disturbances": {**IMPULSE, "impulse": 3.0}}, r"disturbances\[0\]\.impulse: expected two numbers"),
    ({"disturbances": {**IMPULSE, "at": -3}}, r"disturbances\[0\]\.at: expected a whole number >= 0"),
    ({"disturbances": {**IMPULSE, "body": None, "torque": float("nan")}}, r"disturbances\[0\]\.torque: must be"),
    # perturbations
    ({"perturbations": {**SCALE, "scale": float("nan")}}, r"perturbations\[0\]\.scale: must be a finite number"),
    ({"perturbations": {**SCALE, "scale": [1.0]}}, r"perturbations\[0\]\.scale: expected a number"),
    ({"perturbations": {**SCALE, "param": 7}}, r"perturbations\[0\]\.param: expected a string, got 7"),
    # other options
    ({"backend": 5}, r'backend: expected "rapier" or "reference", got 5'),
    ({"record": 5}, r"record: expected a file path"),
    ({"level": np.str_("brutal")}, r"unknown level `brutal`"),
]


@pytest.mark.parametrize("options,match", BAD_OPTIONS)
def test_bad_options_name_the_option_and_the_value(options, match):
    with pytest.raises((ValueError, TypeError)) as e:
        cpsbench.make("cartpole", **options)
    clean(e, match)


@pytest.mark.parametrize("options,match", BAD_OPTIONS)
def test_the_vector_env_refuses_the_same_options(options, match):
    if "record" in options:
        pytest.skip("a vector env has no record option")
    with pytest.raises((ValueError, TypeError)) as e:
        cpsbench.make_vec("cartpole", 2, **options)
    clean(e, match)


def test_numpy_scalars_in_options_are_numbers():
    env = cpsbench.make(
        "cartpole",
        sigma=np.float32(0.01),
        sensor_delay=np.int64(1),
        horizon=np.int64(50),
        obs_noise=np.array([0.01, 0.0, 0.01, 0.0], dtype=np.float32),
        faults=[{"kind": "sensor-bias", "value": np.float32(0.25), "onset": np.int64(3)}],
        disturbances={"kind": "impulse", "body": "pole", "impulse": np.array([0.1, 0.0]), "at": np.uint8(4)},
        perturbations={"param": "bodies.pole.mass", "scale": np.float64(1.1)},
    )
    assert env.horizon == 50
    obs, _ = env.reset(seed=0, options={"state": np.array([0.0, 0.0, 0.01, 0.0], dtype=np.float32)})
    assert np.isfinite(obs).all()
    for _ in range(10):
        obs, *_ = env.step(np.int64(1))
    assert np.isfinite(obs).all()


def test_reference_backend_errors_say_backend_not_a_flag():
    with pytest.raises(ValueError) as e:
        cpsbench.make("cartpole", "reference", disturbances=IMPULSE)
    assert 'backend="rapier"' in clean(e, "disturbances")


@pytest.mark.parametrize(
    "action,match",
    [
        (10**30, r"action 1000000000000000000000000000000 is out of range: this plant has 2 actions"),
        (-(10**30), r"out of range"),
        (2, r"action 2 is out of range"),
        (np.uint64(2**64 - 1), r"out of range"),
        (np.int64(-1), r"out of range"),
        (1.0, r"action must be an integer"),
        (float("nan"), r"action must be an integer"),
        ("1", r"action must be an integer"),
        (None, r"action must be an integer"),
        (np.array([1]), r"action must be an integer"),
        (np.bool_(True), r"action must be an integer"),
    ],
)
def test_bad_discrete_actions(action, match):
    env = cpsbench.make("cartpole")
    env.reset(seed=0)
    with pytest.raises(cpsbench.InvalidAction) as e:
        env.step(action)
    clean(e, match)
    assert isinstance(e.value, ValueError) and isinstance(e.value, gym.error.InvalidAction)
    env.step(0)  # nothing moved, the episode goes on


@pytest.mark.parametrize(
    "actions,match",
    [
        ([10**30, 0], r"expected integers"),
        (np.array([0, 2**40]), r"actions\[1\] = 1099511627776 is out of range"),
        (np.array([0, -1]), r"actions\[1\] = -1 is out of range"),
        (np.array([np.nan, 0]), r"expected integers"),
        (np.array([0, 1, 0]), r"expected shape \(2,\)"),
        (np.array([], dtype=np.int64), r"expected shape \(2,\)"),
    ],
)
def test_bad_vector_actions(actions, match):
    envs = cpsbench.make_vec("cartpole", 2)
    envs.reset(seed=0)
    with pytest.raises(cpsbench.InvalidAction) as e:
        envs.step(actions)
    clean(e, match)


def test_nan_actions_are_one_error_class_for_env_and_vector_env():
    env = cpsbench.make("pendulum-continuous")
    env.reset(seed=0)
    envs = cpsbench.make_vec("pendulum-continuous", 3)
    envs.reset(seed=0)
    for bad in (float("nan"), [float("nan")], np.float32("nan")):
        with pytest.raises(cpsbench.InvalidAction) as e1:
            env.step(bad)
        clean(e1, "NaN")
    for bad in (np.full(3, np.nan), [[0.0], [np.nan], [0.0]]):
        with pytest.raises(cpsbench.InvalidAction) as e2:
            envs.step(bad)
        clean(e2, "NaN")
    for bad in (10**400, True, "1.0", 1 + 1j, [np.bool_(True)]):
        with pytest.raises(cpsbench.InvalidAction):
            env.step(bad)
    for bad in ([10**400, 0, 0], [True, False, True], ["1", "0", "0"], np.ones(3, dtype=complex)):
        with pytest.raises(cpsbench.InvalidAction):
            envs.step(bad)


@pytest.mark.parametrize(
    "state,match",
    [
        ("abcd", r'options\["state"\]: expected 4 numbers'),
        ([[0.0, 0.0], [0.0, 0.0]], r'options\["state"\]: expected 4 numbers .* flat list'),
        ([0.0, 0.0, None, 0.0], r'options\["state"\]: expected 4 numbers'),
        ([10**400, 0, 0, 0], r'options\["state"\]: expected 4 numbers'),
        ([1e300, 0.0, 0.0, 0.0], r'options\["state"\]\[0\] = 1e300 is beyond float32'),
        ([0.0, -1e39, 0.0, 0.0], r'options\["state"\]\[1\] = -1e39 is beyond float32'),
        ([0.0, 0.0, np.inf, 0.0], r'options\["state"\]: invalid state: values must be finite'),
        ([0.0] * 5, r"expected 4 values"),
    ],
)
def test_bad_reset_states(state, match):
    for backend in ("rapier", "reference"):
        env = cpsbench.make("cartpole", backend)
        with pytest.raises(ValueError) as e:
            env.reset(seed=0, options={"state": state})
        clean(e, match)


def test_record_after_close_is_an_error(tmp_path):
    path = tmp_path / "run.rrd"
    env = cpsbench.make("cartpole", record=path)
    env.reset(seed=0)
    env.step(0)
    env.close()
    size = path.stat().st_size
    for call in (lambda: env.reset(seed=1), lambda: env.step(0), lambda: env._native.reset(0, None)):
        with pytest.raises(RuntimeError) as e:
            call()
        clean(e, "closed")
    env.close()  # still idempotent
    assert path.stat().st_size == size, "nothing was appended or rewritten"

    plain = cpsbench.make("cartpole")
    plain.close()
    with pytest.raises(RuntimeError, match="closed"):
        plain.reset(seed=0)
    envs = cpsbench.make_vec("cartpole", 2)
    envs.close()
    with pytest.raises(RuntimeError, match="closed"):
        envs.reset(seed=0)


def run_python(code: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)


@pytest.mark.parametrize(
    "call,match",
    [
        ('cpsbench.make_vec("cartpole", 10**6)', r"num_envs: must be at most 65536, got 1000000"),
        ('cpsbench.make_vec("cartpole", 2**70)', r"num_envs: must be at most 65536"),
        ('cpsbench.make_vec("cartpole", 2, threads=2**70)', r"threads: must be at most 1024"),
        ('cpsbench.make_vec("cartpole", 2, threads=10**5)', r"threads: must be at most 1024"),
        ('cpsbench._native.NativeVecEnv("cartpole", "rapier", "{}", 10**6, 1)', r"num_envs must be at most 65536"),
        ('cpsbench._native.NativeVecEnv("cartpole", "rapier", "{}", 2, 5000)', r"threads must be between 1 and 1024"),
        ('cpsbench.make("cartpole", horizon=2**70)', r"horizon: must be at most 10000000"),
        ('cpsbench.make("cartpole", sensor_delay=10**18)', r"sensor_delay: must be at most"),
    ],
)
def test_allocations_sized_by_input_fail_cleanly(call, match):
    """In a subprocess: before the limits, `make_vec("cartpole", 10**6)` aborted the interpreter."""
    done = run_python(
        f"import cpsbench\ntry:\n    {call}\nexcept (ValueError, MemoryError) as e:\n    print('refused:', e)\n"
    )
    assert done.returncode == 0, done.stderr[-2000:]
    assert re.search(match, done.stdout), done.stdout


def test_record_to_something_that_is_not_a_file_is_refused(tmp_path):
    """A FIFO used to block `close()` forever, with the GIL held."""
    import os

    fifo = tmp_path / "fifo.rrd"
    os.mkfifo(fifo)
    for target in (fifo, "/dev/null"):
        with pytest.raises(ValueError) as e:
            cpsbench.make("cartpole", record=target)
        clean(e, r"record: .* is not a regular file")
    # refused before any episode, not at close() after the run
    for target, match in (
        ("", r"record: the path is empty"),
        (tmp_path / ("x" * 300 + ".rrd"), r"record: cannot write .*File name too long"),
        (str(tmp_path / "nul\x00.rrd"), r"record: cannot write .*NUL"),
        (tmp_path / "..", r"record: .* is a folder"),
    ):
        with pytest.raises(ValueError) as e:
            cpsbench.make("cartpole", record=target)
        msg = clean(e, match)
        assert "record: record:" not in msg
    # made after the env: close() refuses instead of blocking
    later = tmp_path / "later.rrd"
    env = cpsbench.make("cartpole", record=later)
    env.reset(seed=0)
    os.mkfifo(later)
    with pytest.raises(RuntimeError, match="not a regular file"):
        env.close()


def test_envs_that_would_not_fit_in_memory_are_a_memory_error(tmp_path):
    """A plant file with a 10⁷-step horizon lets each env hold a 10⁷-step delay
    line (~1 GB); 10⁴ of them would abort the process, not raise."""
    from conftest import REPO

    src = (REPO / "envs" / "cartpole.toml").read_text()
    path = tmp_path / "long.toml"
    path.write_text(src.replace('name = "cartpole"', 'name = "long"').replace("horizon = 500", "horizon = 10000000"))
    done = run_python(
        "import cpsbench\n"
        "try:\n"
        f"    cpsbench.make_vec({str(path)!r}, 10000, sensor_delay=10**7)\n"
        "except MemoryError as e:\n"
        "    print('refused:', e)\n"
    )
    assert done.returncode == 0, done.stderr[-2000:]
    assert re.search(r"refused: num_envs=10000 would need about .* of memory .* is available", done.stdout), done.stdout
