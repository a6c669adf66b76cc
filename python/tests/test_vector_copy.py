"""Pickle and deepcopy of the native vector env and the SB3 adapter: a copy
taken at any point continues exactly as the original (observations, rewards,
flags, infos, final observations), in every autoreset mode, with noise."""

import copy
import pickle

import numpy as np
import pytest

import cpsbench


def _trace(venv, actions):
    out = []
    for a in actions:
        obs, r, term, trunc, info = venv.step(a)
        row = [obs.tobytes(), r.tobytes(), term.tobytes(), trunc.tobytes()]
        for k in ("state", "t", "episode_seed", "violated", "diverged", "final_obs", "_final_obs"):
            if k in info:
                v = np.asarray(info[k])
                # final_obs is an object array: one observation or None per sub-env.
                row.append(tuple(None if x is None else x.tobytes() for x in v) if v.dtype == object else v.tobytes())
        out.append(row)
    return out


def _actions(venv, n, seed):
    venv.single_action_space.seed(seed)
    return [np.array([venv.single_action_space.sample() for _ in range(venv.num_envs)]) for _ in range(n)]


@pytest.mark.parametrize(
    "plant,options",
    [
        ("cartpole", {}),
        ("cartpole", {"sigma": 0.1, "process_noise": [0.0, 0.05, 0.0, 0.05], "sensor_dropout": 0.1}),
        ("pendulum-continuous", {"obs_noise": 0.05, "level": "hard"}),
        ("ball-beam", {"sensor_delay": 2}),
    ],
)
@pytest.mark.parametrize("mode", ["next_step", "same_step"])
@pytest.mark.parametrize("how", ["pickle", "deepcopy"])
def test_vector_copies_continue_exactly_as_the_original(plant, options, mode, how):
    venv = cpsbench.CpsbenchVectorEnv(plant, 4, threads=2, autoreset_mode=mode, **options)
    venv.reset(seed=5)
    _trace(venv, _actions(venv, 37, 0))  # episodes of different lengths, some reset
    twin = pickle.loads(pickle.dumps(venv)) if how == "pickle" else copy.deepcopy(venv)
    assert twin.num_envs == 4 and twin.autoreset_mode == venv.autoreset_mode
    actions = _actions(venv, 150, 1)
    assert _trace(venv, actions) == _trace(twin, actions), "the copy diverged from the original"


def test_disabled_autoreset_and_fresh_copies():
    venv = cpsbench.CpsbenchVectorEnv("cartpole", 3, autoreset_mode="disabled")
    fresh = copy.deepcopy(venv)
    fresh.reset(seed=1)
    venv.reset(seed=1)
    mask = np.zeros(3, dtype=bool)
    for a in _actions(venv, 30, 2):
        _, _, term, trunc, _ = venv.step(a)
        mask = term | trunc
        if mask.any():
            venv.reset(options={"reset_mask": mask})
    twin = pickle.loads(pickle.dumps(venv))
    for a in _actions(venv, 20, 3):
        o1 = venv.step(a)
        o2 = twin.step(a)
        assert o1[0].tobytes() == o2[0].tobytes()
        m = o1[2] | o1[3]
        if m.any():
            assert venv.reset(options={"reset_mask": m})[0].tobytes() == twin.reset(options={"reset_mask": m})[0].tobytes()


def test_sb3_adapter_deepcopies():
    pytest.importorskip("stable_baselines3")
    from cpsbench.sb3 import make_vec_env

    venv = make_vec_env("cpsbench/CartPole-v1", n_envs=3, seed=4, monitor=False)
    venv.reset()
    for _ in range(30):
        venv.step(np.array([venv.action_space.sample() for _ in range(3)]))
    twin = copy.deepcopy(venv)
    for _ in range(60):
        a = np.array([venv.action_space.sample() for _ in range(3)])
        o1, r1, d1, i1 = venv.step(a)
        o2, r2, d2, i2 = twin.step(a)
        assert o1.tobytes() == o2.tobytes() and r1.tobytes() == r2.tobytes() and (d1 == d2).all()
        for x, y in zip(i1, i2):
            assert x.keys() == y.keys()
            if "terminal_observation" in x:
                assert x["terminal_observation"].tobytes() == y["terminal_observation"].tobytes()


def test_a_tampered_snapshot_is_refused_by_name():
    venv = cpsbench.CpsbenchVectorEnv("cartpole", 2)
    venv.reset(seed=0)
    venv.step(np.array([0, 1]))
    state = venv.__getstate__()
    state["_snapshot"] = state["_snapshot"].replace('"autoreset":"next_step"', '"autoreset":"sometimes"')
    twin = cpsbench.CpsbenchVectorEnv.__new__(cpsbench.CpsbenchVectorEnv)
    with pytest.raises(ValueError, match="autoreset mode"):
        twin.__setstate__(state)
