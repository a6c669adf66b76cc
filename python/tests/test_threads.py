"""Envs and vector envs from several Python threads: calls take turns, nothing
deadlocks, and no Rust panic reaches Python as pyo3's `PanicException` (a
`BaseException` that `except Exception` does not catch).

A deadlock cannot be caught in-process, so the scenarios that could hang run
in a subprocess with a timeout.
"""

from __future__ import annotations

import subprocess
import sys
import textwrap
import threading

import gymnasium as gym
import numpy as np
import pytest

import cpsbench


def run_isolated(script: str, timeout: float = 120.0) -> str:
    """Runs `script` in a fresh interpreter; a hang is a test failure, not a hung suite."""
    try:
        done = subprocess.run(
            [sys.executable, "-c", textwrap.dedent(script)],
            capture_output=True,
            text=True,
            timeout=timeout,
        )
    except subprocess.TimeoutExpired:
        pytest.fail(f"deadlock: the script did not finish in {timeout} s")
    assert done.returncode == 0, done.stderr
    return done.stdout


def in_threads(targets, timeout: float = 60.0) -> list[BaseException]:
    """Runs every callable in its own thread; returns every exception raised, BaseExceptions included."""
    errors: list[BaseException] = []

    def wrap(f):
        def run():
            try:
                f()
            except BaseException as e:  # noqa: BLE001 - a PanicException is exactly what we look for
                errors.append(e)

        return run

    threads = [threading.Thread(target=wrap(f), daemon=True) for f in targets]
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout)
        assert not t.is_alive(), "a thread did not finish"
    return errors


def test_two_threads_stepping_one_vector_env_take_turns():
    out = run_isolated(
        """
        import threading
        import numpy as np
        import cpsbench

        envs = cpsbench.make_vec("cartpole", num_envs=8, threads=2)
        envs.reset(seed=0)
        counts = []
        errors = []

        def worker(k):
            rng = np.random.default_rng(k)
            n = 0
            try:
                for _ in range(400):
                    obs, r, term, trunc, info = envs.step(rng.integers(0, 2, size=8))
                    assert obs.shape == (8, 4) and info["state"].shape == (8, 4)
                    n += 1
            except BaseException as e:
                errors.append(repr(e))
            counts.append(n)

        ts = [threading.Thread(target=worker, args=(k,)) for k in range(2)]
        for t in ts:
            t.start()
        for t in ts:
            t.join()
        assert errors == [], errors
        assert counts == [400, 400], counts
        print("ok")
        """
    )
    assert out.strip() == "ok"


def test_reading_a_vector_env_while_another_thread_steps_it():
    out = run_isolated(
        """
        import threading
        import numpy as np
        import cpsbench

        envs = cpsbench.make_vec("pendulum", num_envs=16, threads=2)
        envs.reset(seed=1)
        stop = threading.Event()
        errors = []

        def stepper():
            try:
                for _ in range(500):
                    envs.step(np.zeros(16, dtype=np.int64))
            except BaseException as e:
                errors.append(repr(e))
            stop.set()

        def reader():
            try:
                while not stop.is_set():
                    assert envs.threads >= 1 and envs.shared_worlds >= 0
                    envs._native.states()
                    envs._native.applied_actions()
                    envs._native.diverged()
            except BaseException as e:
                errors.append(repr(e))

        ts = [threading.Thread(target=f) for f in (stepper, reader)]
        for t in ts:
            t.start()
        for t in ts:
            t.join()
        assert errors == [], errors
        print("ok")
        """
    )
    assert out.strip() == "ok"


def test_an_env_made_in_one_thread_is_used_in_another():
    env = cpsbench.make("cartpole")
    env.reset(seed=0)
    results = []

    def use():
        obs, info = env.reset(seed=5)
        for _ in range(20):
            obs, r, term, trunc, info = env.step(1)
            if term or trunc:
                break
        results.append(info["t"])
        env.close()

    assert in_threads([use]) == []
    assert results and results[0] > 0
    # and the owner thread still gets a clean error, not a panic, after close
    with pytest.raises(RuntimeError, match="closed"):
        env.reset(seed=0)


def test_two_threads_sharing_one_env_take_turns():
    env = cpsbench.make("cartpole")
    env.reset(seed=0)

    def worker():
        for _ in range(300):
            try:
                env.step(0)
            except gym.error.ResetNeeded:
                env.reset()

    errors = in_threads([worker, worker])
    assert errors == [], [repr(e) for e in errors]


def episode(env, seed: int) -> tuple[float, int]:
    env.reset(seed=seed)
    ret, n = 0.0, 0
    while True:
        _, r, term, trunc, _ = env.step(n % 2)
        ret, n = ret + r, n + 1
        if term or trunc:
            return ret, n


def test_many_envs_each_in_its_own_thread_give_the_sequential_results():
    seeds = list(range(8))
    # Made here, used there: each env crosses a thread boundary once.
    envs = [cpsbench.make("pendulum", sigma=0.1, horizon=200) for _ in seeds]
    got: dict[int, tuple[float, int]] = {}

    def runner(i):
        return lambda: got.__setitem__(i, episode(envs[i], seeds[i]))

    assert in_threads([runner(i) for i in range(len(seeds))]) == []
    want = {i: episode(cpsbench.make("pendulum", sigma=0.1, horizon=200), s) for i, s in enumerate(seeds)}
    assert got == want

    # Vector envs too, each stepped by its own thread, concurrently (the GIL is released).
    vecs = [cpsbench.make_vec("cartpole", num_envs=4, threads=1) for _ in range(4)]
    finals: dict[int, np.ndarray] = {}

    def vec_runner(k):
        def run():
            v = vecs[k]
            v.reset(seed=10 * k)
            for _ in range(100):
                obs, *_ = v.step(np.ones(4, dtype=np.int64))
            finals[k] = obs

        return run

    assert in_threads([vec_runner(k) for k in range(4)]) == []
    for k in range(4):
        v = cpsbench.make_vec("cartpole", num_envs=4, threads=1)
        v.reset(seed=10 * k)
        for _ in range(100):
            obs, *_ = v.step(np.ones(4, dtype=np.int64))
        np.testing.assert_array_equal(finals[k], obs)


def test_native_objects_have_no_thread_affinity():
    """The extension's classes themselves, without the Python wrappers' locks."""
    native = cpsbench.make("acrobot")._native
    errors = in_threads([lambda: native.reset(3, None), lambda: native.observation_bounds()])
    assert errors == [], [repr(e) for e in errors]
    assert not any(type(e).__name__ == "PanicException" for e in errors)


@pytest.mark.parametrize("make", [lambda: cpsbench.make("cartpole"), lambda: cpsbench.make_vec("cartpole", 2)])
def test_a_rust_panic_is_a_runtime_error_and_the_object_says_it_is_unusable(make):
    env = make()
    env.reset(seed=0)
    errors: list[BaseException] = []
    try:
        env._native._panic_for_tests()
    except BaseException as e:  # noqa: BLE001 - before the boundary, this was a PanicException
        errors.append(e)
    assert len(errors) == 1 and isinstance(errors[0], RuntimeError), repr(errors)
    assert "internal error in cpsbench (a deliberate panic)" in str(errors[0])
    with pytest.raises(RuntimeError, match="unusable"):
        env.reset(seed=0)
    # and from another thread too
    errs = in_threads([lambda: env.reset(seed=1)])
    assert len(errs) == 1 and isinstance(errs[0], RuntimeError) and "unusable" in str(errs[0])
