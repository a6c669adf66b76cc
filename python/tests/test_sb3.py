"""Stable-Baselines3 on cpsbench: the first lines an SB3 user writes, and the
fast path (`cpsbench.sb3`), checked step for step against SB3's own DummyVecEnv."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

sb3 = pytest.importorskip("stable_baselines3")

import gymnasium as gym  # noqa: E402
from stable_baselines3 import DQN, PPO, SAC  # noqa: E402
from stable_baselines3.common.env_checker import check_env  # noqa: E402
from stable_baselines3.common.env_util import make_vec_env as sb3_make_vec_env  # noqa: E402
from stable_baselines3.common.vec_env import DummyVecEnv, VecEnv, VecNormalize  # noqa: E402

import cpsbench  # noqa: E402
from cpsbench.sb3 import CpsbenchSB3VecEnv, make_vec_env  # noqa: E402

from conftest import REPO  # noqa: E402


def test_ppo_from_a_string_id_and_from_sb3s_make_vec_env():
    PPO("MlpPolicy", "cpsbench/CartPole-v1", n_steps=64, device="cpu").learn(128)
    venv = sb3_make_vec_env("cpsbench/CartPole-v1", n_envs=4, seed=0)
    PPO("MlpPolicy", venv, n_steps=32, device="cpu").learn(256)


def _sb3_warnings(env) -> set[str]:
    import warnings

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env, warn=True)
    return {str(w.message) for w in caught}


@pytest.mark.parametrize("plant", cpsbench.builtin_plants())
def test_sb3s_check_env_warns_no_more_than_for_gymnasiums_own_envs(plant):
    # SB3 says nothing of Gymnasium's CartPole-v1 and recommends a [-1, 1] box for
    # its Pendulum-v1: a cpsbench plant may get those warnings and no other.
    theirs = _sb3_warnings(gym.make("CartPole-v1").unwrapped) | _sb3_warnings(gym.make("Pendulum-v1").unwrapped)
    assert _sb3_warnings(cpsbench.make(plant)) - theirs == set()


def _trace(venv: VecEnv, steps: int, seed: int):
    venv.seed(seed)
    obs = venv.reset()
    out = [obs.copy()]
    rng = np.random.default_rng(seed)
    for _ in range(steps):
        actions = rng.integers(0, 2, size=venv.num_envs)
        obs, rewards, dones, infos = venv.step(actions)
        out.append((obs.copy(), rewards.copy(), dones.copy()))
        for i in np.flatnonzero(dones):
            out.append((i, infos[i]["terminal_observation"].copy(), infos[i]["TimeLimit.truncated"]))
    return out


def _same(a, b):
    assert len(a) == len(b)
    for x, y in zip(a, b):
        if isinstance(x, np.ndarray):
            np.testing.assert_array_equal(x, y)
        else:
            assert len(x) == len(y)
            for u, v in zip(x, y):
                np.testing.assert_array_equal(np.asarray(u), np.asarray(v))


def test_the_fast_path_steps_exactly_as_sb3s_dummy_vec_env():
    """Same seeds, same actions: same observations, rewards, dones, terminal
    observations and TimeLimit flags as SB3's DummyVecEnv of single envs."""
    ours = make_vec_env("cpsbench/CartPole-v1", n_envs=4, monitor=False)
    theirs = DummyVecEnv([lambda: gym.make("cpsbench/CartPole-v1") for _ in range(4)])
    _same(_trace(ours, 300, 7), _trace(theirs, 300, 7))
    # Truncation by the horizon is flagged as SB3 wants it.
    short = make_vec_env("cpsbench/PendulumDiscrete-v0", n_envs=2, monitor=False, horizon=5)
    short.reset()
    for _ in range(5):
        _, _, dones, infos = short.step(np.zeros(2, dtype=np.int64))
    assert dones.all() and all(i["TimeLimit.truncated"] for i in infos)
    assert all("terminal_observation" in i and "violated" in i for i in infos)


def test_the_adapter_trains_ppo_dqn_and_sac_unchanged():
    venv = make_vec_env("cpsbench/CartPole-v1", n_envs=8, seed=0)
    model = PPO("MlpPolicy", venv, n_steps=64, device="cpu", seed=0).learn(2048)
    assert len(model.ep_info_buffer) > 0, "VecMonitor reports episodes to SB3's logger"
    DQN("MlpPolicy", make_vec_env("cartpole", n_envs=2), learning_starts=100, device="cpu").learn(600)
    SAC("MlpPolicy", make_vec_env("pendulum-continuous", n_envs=2), learning_starts=50, device="cpu").learn(200)
    VecNormalize(make_vec_env("cartpole", n_envs=4)).reset()


def test_the_adapter_answers_sb3s_questions_and_refuses_the_rest():
    venv = CpsbenchSB3VecEnv("cpsbench/CartPole-v1", 3)
    assert venv.get_attr("render_mode") == [None] * 3
    assert venv.env_is_wrapped(gym.Wrapper) == [False] * 3
    with pytest.raises(AttributeError, match="Rust objects"):
        venv.get_attr("gravity")
    with pytest.raises(AttributeError):
        venv.env_method("reset")
    with pytest.raises(TypeError, match="SAME_STEP"):
        CpsbenchSB3VecEnv("cartpole", 2, autoreset_mode="next_step")
    with pytest.raises(ValueError, match="not a cpsbench id"):
        make_vec_env("cpsbench/NoSuchPlant-v9", 2)
    venv.reset()
    with pytest.raises(cpsbench.InvalidAction):
        venv.step(np.array([0, 5, 0]))


def _example(name: str, *args: str) -> str:
    r = subprocess.run(
        [sys.executable, str(REPO / "examples" / "python" / name), *args],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert r.returncode == 0, r.stderr
    return r.stdout


def test_example_sb3_ppo_runs_both_paths():
    for path in ("native", "dummy"):
        out = _example("sb3_ppo.py", "--path", path, "--steps", "2048", "--envs", "4")
        assert "steps/s" in out and "evaluation return" in out, out


def test_example_cleanrl_ppo_runs():
    out = _example("cleanrl_ppo.py", "--steps", "4096", "--envs", "4", "--rollout", "128")
    assert "episodes" in out and "mean return" in out, out


def test_sb3s_vec_video_recorder_records_cpsbench_frames(tmp_path):
    pytest.importorskip("moviepy")
    from stable_baselines3.common.vec_env import VecVideoRecorder

    venv = DummyVecEnv([lambda: gym.make("cpsbench/CartPole-v1", render_mode="rgb_array")] * 2)
    rec = VecVideoRecorder(venv, str(tmp_path), record_video_trigger=lambda step: step == 0, video_length=20)
    rec.seed(0)
    rec.reset()
    for _ in range(25):
        rec.step(np.array([venv.action_space.sample() for _ in range(2)]))
    rec.close()
    videos = list(tmp_path.glob("*.mp4"))
    assert videos and videos[0].stat().st_size > 1000, videos


def test_example_sb3_baselines_trains_exports_and_scores(tmp_path, cpsbench_bin):
    pytest.importorskip("onnx")
    import os

    out = tmp_path / "sb3"
    args = ["--out", str(out), "--budget", "0.01", "--plants", "cartpole", "--seeds", "0,1", "--algos", "ppo,dqn"]
    r = subprocess.run(
        [sys.executable, str(REPO / "examples" / "python" / "sb3_baselines.py"), *args],
        capture_output=True, text=True, timeout=600, env={**os.environ, "CPSBENCH_BIN": str(cpsbench_bin)},
    )
    assert r.returncode == 0, r.stderr
    models = sorted(p.name for p in (out / "models" / "cartpole").iterdir())
    assert models == ["dqn_s0.onnx", "dqn_s1.onnx", "ppo_s0.onnx", "ppo_s1.onnx"]
    table = (out / "table.md").read_text()
    assert "| ppo |" in table and "| dqn |" in table and "level hard" in table, table
    # Resumable: a second run trains nothing and scores again.
    r = subprocess.run(
        [sys.executable, str(REPO / "examples" / "python" / "sb3_baselines.py"), *args],
        capture_output=True, text=True, timeout=600, env={**os.environ, "CPSBENCH_BIN": str(cpsbench_bin)},
    )
    assert r.returncode == 0 and " steps in " not in r.stdout, r.stdout
    assert len((out / "train.csv").read_text().splitlines()) == 5
