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


# Every value here is inside float32's range (the library refuses larger ones
# at load); the faults compound past it, as a real overflow does.
BIG = 3e38
GAINS = [{"kind": "sensor-gain", "value": BIG, "onset": 3}] * 2
BIASES = [{"kind": "sensor-bias", "value": BIG, "onset": 3}] * 2


@pytest.mark.parametrize("backend", ["rapier", "reference"])
@pytest.mark.parametrize("faults", [GAINS, BIASES], ids=["gain", "bias"])
def test_compounding_sensor_faults_end_the_episode_as_diverged(backend, faults):
    env = cpsbench.make("cartpole", backend, faults=faults)
    obs0, _ = env.reset(seed=0)
    t, (obs, r, term, trunc, info) = run(env)
    assert t == 3 and term and info["diverged"] and r == 0.0
    assert np.isfinite(info["state"]).all()
    with pytest.raises(Exception, match="reset"):
        env.step(0)


@pytest.mark.parametrize("backend", ["rapier", "reference"])
def test_huge_process_noise_diverges(backend):
    env = cpsbench.make("cartpole", backend, process_noise=BIG)
    flagged = 0
    for seed in range(5):
        env.reset(seed=seed)
        t, (obs, r, term, trunc, info) = run(env)
        flagged += info["diverged"]
    assert flagged > 0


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
        {"faults": [{"kind": "sensor-bias", "value": BIG}] * 2},
        {"faults": [{"kind": "sensor-gain", "value": BIG, "obs": "x_dot"}, {"kind": "sensor-bias", "value": BIG}] * 2},
        {"obs_noise": BIG, "faults": {"kind": "sensor-bias", "value": BIG}},
    ],
)
def test_a_first_observation_float32_cannot_carry_is_refused_at_reset(options):
    env = cpsbench.make("cartpole", **options)
    with pytest.raises(RuntimeError, match=r"diverged at the reset: observation \d .*beyond float32"):
        for seed in range(5):  # obs_noise can land inside on a lucky draw
            env.reset(seed=seed)
    with pytest.raises(Exception, match="reset"):
        env.step(0)
    envs = cpsbench.make_vec("cartpole", 3, **options)
    with pytest.raises(RuntimeError, match=r"sub-env \d: the episode diverged at the reset"):
        for seed in range(5):
            envs.reset(seed=seed)


@pytest.mark.parametrize(
    "options",
    [
        {"sigma": 1e300},
        {"obs_noise": 1e300},
        {"process_noise": 1e300},
        {"faults": {"kind": "sensor-bias", "value": 1e300}},
        {"faults": {"kind": "sensor-gain", "value": 1e300, "onset": 3}},
    ],
)
def test_values_past_float32_never_give_an_infinite_observation(options):
    """Refused when the env is made (naming the option), or flagged: never delivered."""
    try:
        env = cpsbench.make("cartpole", **options)
    except ValueError as e:
        assert list(options)[0] in str(e)
        return
    try:
        env.reset(seed=0)
    except RuntimeError as e:
        assert "diverged at the reset" in str(e)
        return
    t, (obs, r, term, trunc, info) = run(env)
    assert info["diverged"] and term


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
    faults = [{"kind": "sensor-gain", "value": BIG, "onset": 2}] * 2
    envs = cpsbench.make_vec("pendulum", 3, faults=faults, horizon=50)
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
    envs = cpsbench.make_vec("cartpole", 4, "reference", process_noise=BIG)
    envs.reset(seed=0)
    seen = np.zeros(4, dtype=bool)
    for _ in range(20):
        obs, r, term, trunc, info = envs.step(np.zeros(4, dtype=np.int64))
        assert np.isfinite(obs).all() and np.isfinite(r).all()
        assert (term[info["diverged"]]).all()
        seen |= info["diverged"]
    assert seen.any()


def test_ordinary_episodes_never_diverge():
    env = cpsbench.make("cartpole", sigma=0.5)
    for seed in range(5):
        env.reset(seed=seed)
        _, (*_, info) = run(env)
        assert not info["diverged"]
