"""The vector env: Gymnasium's VectorEnv API, NEXT_STEP autoreset, seeding, threads."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

import cpsbench


def rollout(envs, steps=300, seed=4):
    rng = np.random.default_rng(0)
    obs, _ = envs.reset(seed=seed)
    out = [obs]
    for _ in range(steps):
        a = rng.integers(0, envs.single_action_space.n, size=envs.num_envs)
        obs, r, term, trunc, info = envs.step(a)
        out += [obs, r[:, None], term[:, None], trunc[:, None], info["state"]]
    return np.concatenate([np.asarray(x, dtype=np.float64).reshape(envs.num_envs, -1) for x in out], axis=1)


def test_vector_env_api_and_spaces():
    envs = cpsbench.make_vec("cartpole", num_envs=8)
    assert isinstance(envs, gym.vector.VectorEnv)
    assert envs.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    obs, info = envs.reset(seed=0)
    assert obs.shape == (8, 4) and obs.dtype == np.float32
    assert envs.observation_space.contains(obs)
    assert isinstance(envs.action_space, gym.spaces.MultiDiscrete)
    obs, r, term, trunc, info = envs.step(envs.action_space.sample())
    assert r.dtype == np.float64 and term.dtype == np.bool_ and trunc.shape == (8,)
    assert info["state"].shape == (8, 4) and info["_state"].all()
    assert info["applied_action"].shape == (8,)
    envs.close()


def test_gymnasium_make_vec_uses_the_rust_vector_env():
    envs = gym.make_vec("cpsbench/Acrobot-v1", num_envs=3, sigma=0.01)
    assert isinstance(envs.unwrapped, cpsbench.CpsbenchVectorEnv)
    obs, _ = envs.reset(seed=1)
    assert obs.shape == (3, 6)


@pytest.mark.parametrize("plant, worlds", [("cartpole", (1, 2, 0)), ("ball-beam", (0, 0, 0))])
def test_results_do_not_depend_on_the_thread_count(plant, worlds):
    # cartpole: one shared world of 6, two of 3, none (a group per sub-env);
    # ball-beam has contact bodies and never shares.
    envs = [cpsbench.make_vec(plant, num_envs=6, threads=t) for t in (1, 2, 6)]
    assert tuple(e.shared_worlds for e in envs) == worlds
    one, two, many = (rollout(e) for e in envs)
    np.testing.assert_array_equal(one, two)
    np.testing.assert_array_equal(one, many)


def test_sub_env_i_replays_the_single_env_seeded_with_seed_plus_i_with_next_step_autoreset():
    n, seed = 4, 100
    envs = cpsbench.make_vec("cartpole", num_envs=n, sigma=0.02)
    single = [cpsbench.make("cartpole", sigma=0.02) for _ in range(n)]
    obs, _ = envs.reset(seed=seed)
    ref = [e.reset(seed=seed + i)[0] for i, e in enumerate(single)]
    np.testing.assert_array_equal(obs, np.stack(ref))
    done = [False] * n
    resets = 0
    for t in range(250):
        a = np.array([(t + i) % 2 if t % 7 else 1 for i in range(n)])
        obs, r, term, trunc, _ = envs.step(a)
        for i, e in enumerate(single):
            if done[i]:
                y, _ = e.reset()
                assert r[i] == 0.0 and not term[i] and not trunc[i], "NEXT_STEP: the reset step"
                resets += 1
                done[i] = False
            else:
                y, ri, ti, tri, _ = e.step(int(a[i]))
                assert (r[i], term[i], trunc[i]) == (ri, ti, tri)
                done[i] = ti or tri
            np.testing.assert_array_equal(obs[i], y)
    assert resets >= n, "every sub-env went through an autoreset"


def test_seed_lists_and_continuing_runs():
    envs = cpsbench.make_vec("pendulum", num_envs=3)
    a, _ = envs.reset(seed=[7, 8, 9])
    b, _ = envs.reset(seed=7)
    np.testing.assert_array_equal(a, b)
    c, _ = envs.reset()
    assert not np.array_equal(b, c), "reset() continues each run"
    d, _ = envs.reset(seed=[None, 8, None])
    np.testing.assert_array_equal(d[1], a[1])


def test_bad_vector_calls_are_clear_errors():
    with pytest.raises(ValueError, match="num_envs"):
        cpsbench.make_vec("cartpole", num_envs=0)
    with pytest.raises(ValueError, match="threads"):
        cpsbench.make_vec("cartpole", num_envs=2, threads=0)
    with pytest.raises(TypeError, match="record"):
        cpsbench.make_vec("cartpole", num_envs=2, record="x.rrd")
    envs = cpsbench.make_vec("cartpole", num_envs=2)
    with pytest.raises(RuntimeError, match="before reset"):
        envs.step(np.array([0, 0]))
    obs, _ = envs.reset(seed=0)
    with pytest.raises(ValueError, match=r"shape \(2,\)"):
        envs.step(np.array([0, 0, 0]))
    with pytest.raises(ValueError, match="integers"):
        envs.step(np.array([0.0, 1.0]))
    with pytest.raises(ValueError, match=r"actions\[1\] = 5 is out of range"):
        envs.step(np.array([0, 5]))
    with pytest.raises(ValueError, match="seed"):
        envs.reset(seed=[1])
    # nothing moved
    obs2, *_ = envs.step(np.array([0, 0]))
    assert obs2.shape == (2, 4)
