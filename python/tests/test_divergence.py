"""Non-finite values never pass as results.

Observations reach Python as float32. A reading float32 cannot carry (a noise
or fault far too large, a state past its range) would arrive as ±inf; instead
the step ends the episode as diverged (``terminated``, ``info["diverged"]``),
as a non-finite state does on the command line, and the observation returned
is the last one that could be delivered. A reset whose very first observation
cannot be carried raises: there is no episode to run.
"""

from __future__ import annotations

import numpy as np
import pytest

import cpsbench

F32_MAX = float(np.finfo(np.float32).max)


def run(env, action=1, steps=600):
    """Steps until the episode ends; returns (steps, the last step's result)."""
    for t in range(1, steps + 1):
        obs, r, term, trunc, info = env.step(action)
        assert np.isfinite(obs).all(), (t, obs)
        assert np.isfinite(r), (t, r)
        if term or trunc:
            return t, (obs, r, term, trunc, info)
    raise AssertionError("the episode did not end")


@pytest.mark.parametrize("backend", ["rapier", "reference"])
def test_a_huge_sensor_gain_ends_the_episode_as_diverged(backend):
    env = cpsbench.make("cartpole", backend, faults={"kind": "sensor-gain", "value": 1e300, "onset": 3})
    env.reset(seed=0)
    t, (obs, r, term, trunc, info) = run(env)
    assert t == 3 and term and info["diverged"] and r == 0.0
    with pytest.raises(Exception, match="reset"):
        env.step(0)


@pytest.mark.parametrize("backend", ["rapier", "reference"])
def test_huge_process_noise_diverges(backend):
    env = cpsbench.make("cartpole", backend, process_noise=1e300)
    env.reset(seed=0)
    t, (obs, r, term, trunc, info) = run(env)
    assert t == 1 and term and info["diverged"]


def test_a_large_sigma_diverges_when_a_reading_leaves_float32():
    # σ = 1.5e38 keeps most readings inside float32 (±3.4e38) and carries some out.
    env = cpsbench.make("cartpole", sigma=1.5e38)
    outcomes = []
    for seed in range(20):
        try:
            env.reset(seed=seed)
        except RuntimeError as e:
            assert "diverged at the reset" in str(e)
            outcomes.append("reset")
            continue
        t, (*_, info) = run(env)
        outcomes.append("diverged" if info["diverged"] else "ended")
    assert "diverged" in outcomes and "reset" in outcomes, outcomes


@pytest.mark.parametrize(
    "options",
    [
        {"sigma": 1e300},
        {"obs_noise": 1e300},
        {"faults": {"kind": "sensor-bias", "value": 1e300}},
        {"faults": {"kind": "sensor-gain", "value": 1e300, "obs": "theta"}},
    ],
)
def test_a_first_observation_float32_cannot_carry_is_refused_at_reset(options):
    env = cpsbench.make("cartpole", **options)
    with pytest.raises(RuntimeError, match=r"diverged at the reset: observation \d .*beyond float32"):
        env.reset(seed=0)
    with pytest.raises(Exception, match="reset"):
        env.step(0)
    envs = cpsbench.make_vec("cartpole", 3, **options)
    with pytest.raises(RuntimeError, match=r"sub-env 0: the episode diverged at the reset"):
        envs.reset(seed=0)


def test_a_start_state_past_float32_is_refused():
    env = cpsbench.make("cartpole", "reference")
    with pytest.raises(ValueError, match=r"beyond float32's range \(±3\.4028235e38\)"):
        env.reset(seed=0, options={"state": [1e300, 0, 0, 0]})
    # inside float32, however large, is a state like any other: the cart leaves the rail
    for backend in ("rapier", "reference"):
        env = cpsbench.make("cartpole", backend)
        obs, info = env.reset(seed=0, options={"state": [0.0, 3e38, 0.0, 0.0]})
        assert np.isfinite(obs).all() and not info["diverged"]
        t, (obs, r, term, trunc, info) = run(env)
        assert t == 1 and term and not info["diverged"]


def test_the_vector_env_flags_divergence_and_autoresets():
    fault = {"kind": "sensor-gain", "value": 1e300, "onset": 2}
    envs = cpsbench.make_vec("pendulum", 3, faults=fault, horizon=50)
    obs, info = envs.reset(seed=0)
    assert not info["diverged"].any() and info["_diverged"].all()
    for t in range(1, 3):
        obs, r, term, trunc, info = envs.step(np.zeros(3, dtype=np.int64))
        assert np.isfinite(obs).all()
    assert term.all() and info["diverged"].all() and (r == 0).all()
    # NEXT_STEP: the next step resets every sub-env
    obs, r, term, trunc, info = envs.step(np.zeros(3, dtype=np.int64))
    assert np.isfinite(obs).all() and not term.any() and not info["diverged"].any()


def test_vector_env_process_noise_diverges():
    envs = cpsbench.make_vec("cartpole", 2, "reference", process_noise=1e300)
    envs.reset(seed=0)
    obs, r, term, trunc, info = envs.step(np.zeros(2, dtype=np.int64))
    assert np.isfinite(obs).all() and term.all() and info["diverged"].all()


def test_ordinary_episodes_never_diverge():
    env = cpsbench.make("cartpole", sigma=0.5)
    for seed in range(5):
        env.reset(seed=seed)
        _, (*_, info) = run(env)
        assert not info["diverged"]
