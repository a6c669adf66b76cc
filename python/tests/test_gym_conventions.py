"""Gymnasium's conventions, as the field's tools rely on them: render modes and
frames, registered specs, seeds that batch, every vectoriser, copies that
continue exactly, one exception type for bad actions, and the native vector
env's autoreset modes and infos."""

from __future__ import annotations

import copy
import functools
import multiprocessing
import pickle

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

import cpsbench


def test_render_mode_rgb_array_gives_frames_that_move():
    env = gym.make("cpsbench/CartPole-v1", render_mode="rgb_array")
    assert "rgb_array" in env.metadata["render_modes"]
    assert env.metadata["render_fps"] == pytest.approx(50.0)
    env.reset(seed=0)
    first = env.render()
    assert first.shape == (400, 600, 3) and first.dtype == np.uint8
    for _ in range(6):
        env.step(0)
    later = env.render()
    assert (first != later).any(), "the pole fell: the frame changed"
    small = cpsbench.make("acrobot", render_mode="rgb_array", render_size=(64, 48))
    small.reset(seed=1)
    assert small.render().shape == (48, 64, 3)


@pytest.mark.parametrize("plant", cpsbench.builtin_plants())
def test_every_plant_renders(plant):
    env = cpsbench.make(plant, render_mode="rgb_array", render_size=(240, 160))
    env.reset(seed=2)
    frames = [env.render()]
    for _ in range(40):
        _, _, term, trunc, _ = env.step(env.action_space.sample())
        frames.append(env.render())
        if term or trunc:
            break
    assert all(f.shape == (160, 240, 3) for f in frames)
    assert len({f.tobytes() for f in frames}) > 1, f"{plant}: no frame differs"


def test_bad_render_modes_and_sizes_are_refused_by_name():
    with pytest.raises(ValueError, match="render_mode"):
        cpsbench.make("cartpole", render_mode="human")
    with pytest.raises(ValueError, match="render_size"):
        cpsbench.make("cartpole", render_mode="rgb_array", render_size=(4, 4))
    with pytest.raises(TypeError, match="render_size"):
        cpsbench.make("cartpole", render_mode="rgb_array", render_size="600x400")
    env = cpsbench.make("cartpole")
    env.reset(seed=0)
    with pytest.warns(UserWarning, match="render_mode"):
        assert env.render() is None


def test_record_video_writes_a_file(tmp_path):
    pytest.importorskip("moviepy")
    env = gym.wrappers.RecordVideo(
        gym.make("cpsbench/CartPole-v1", render_mode="rgb_array"),
        str(tmp_path / "videos"),
        episode_trigger=lambda e: True,
        disable_logger=True,
    )
    env.reset(seed=0)
    for _ in range(30):
        _, _, term, trunc, _ = env.step(env.action_space.sample())
        if term or trunc:
            break
    env.close()
    videos = list((tmp_path / "videos").glob("*.mp4"))
    assert videos and videos[0].stat().st_size > 1000, videos


def test_specs_carry_the_horizon_and_reward_threshold():
    spec = gym.spec("cpsbench/CartPole-v1")
    assert (spec.max_episode_steps, spec.reward_threshold) == (500, 475.0)
    assert gym.spec("cpsbench/MountainCar-v0").max_episode_steps == 200
    assert gym.spec("cpsbench/Acrobot-v1").reward_threshold == -100.0
    for env_id, plant in cpsbench.ids().items():
        assert gym.spec(env_id).max_episode_steps == cpsbench.plant_info(plant)["horizon"]
    # TimeAwareObservation needs the limit.
    env = gym.wrappers.TimeAwareObservation(gym.make("cpsbench/CartPole-v1"))
    env.reset(seed=0)
    # Through gymnasium.make the TimeLimit governs: max_episode_steps moves it either way.
    for steps in (300, 120):
        env = gym.make("cpsbench/PendulumDiscrete-v0", max_episode_steps=steps)
        env.reset(seed=0)
        n, trunc = 0, False
        while not trunc:
            _, _, term, trunc, _ = env.step(1)
            assert not term
            n += 1
        assert n == steps
    # Without gymnasium.make, the plant's horizon (or `horizon=`) truncates.
    assert cpsbench.make("pendulum").horizon == 200


def test_unbounded_dimensions_are_infinite():
    env = cpsbench.make("cartpole")
    assert env.observation_space.high[1] == np.inf and env.observation_space.low[3] == -np.inf
    assert env.observation_space.high[0] == np.float32(4.8)


def test_episode_seeds_are_uint64_and_batch():
    env = cpsbench.make("cartpole")
    big = next(s for s in range(100) if cpsbench.episode_seed(s, 0) >= 2**63)
    _, info = env.reset(seed=big)
    assert isinstance(info["episode_seed"], np.uint64)
    assert int(info["episode_seed"]) == cpsbench.episode_seed(big, 0)
    env.reset(seed=int(info["episode_seed"]))  # a seed taken back as a Python int


@pytest.mark.parametrize(
    "make",
    [
        lambda n: gym.make_vec("cpsbench/CartPole-v1", n, vectorization_mode="sync"),
        lambda n: gym.make_vec("cpsbench/CartPole-v1", n, vectorization_mode="async"),
        lambda n: gym.make_vec("cpsbench/CartPole-v1", n, vectorization_mode="vector_entry_point"),
        lambda n: gym.vector.SyncVectorEnv([lambda: gym.make("cpsbench/CartPole-v1")] * n),
        lambda n: gym.make_vec(
            "cpsbench/CartPole-v1", n, vectorization_mode="async", vector_kwargs={"context": "spawn"}
        ),
        # A spawned worker imports nothing by itself: `cpsbench:` makes gym.make import the
        # package (which registers the ids) first; cpsbench.make needs no registry.
        lambda n: gym.vector.AsyncVectorEnv(
            [functools.partial(gym.make, "cpsbench:cpsbench/CartPole-v1")] * n, context="spawn"
        ),
        lambda n: gym.vector.AsyncVectorEnv([functools.partial(cpsbench.make, "cartpole")] * n, context="spawn"),
        lambda n: gym.vector.AsyncVectorEnv([functools.partial(gym.make, "cpsbench/CartPole-v1")] * n, context="fork"),
    ],
    ids=[
        "make_vec-sync",
        "make_vec-async",
        "make_vec-vector_entry_point",
        "Sync",
        "make_vec-async-spawn",
        "Async-spawn-gym.make",
        "Async-spawn-cpsbench.make",
        "Async-fork",
    ],
)
def test_every_gymnasium_vectoriser_runs(make):
    if "fork" not in multiprocessing.get_all_start_methods():
        pytest.skip("no fork here")
    v = make(4)
    try:
        obs, infos = v.reset(seed=[s * 7 for s in range(4)])
        assert obs.shape == (4, 4)
        # Seeds past 2**63 batch: about half of all episode seeds are.
        for _ in range(60):
            obs, r, term, trunc, infos = v.step(v.action_space.sample())
        assert obs.shape == (4, 4) and r.shape == (4,)
    finally:
        v.close()


def _run(env, actions):
    out = []
    for a in actions:
        obs, r, term, trunc, info = env.step(a)
        out.append((obs.tobytes(), r, term, trunc, info["state"].tobytes()))
        if term or trunc:
            obs, info = env.reset()
            out.append((obs.tobytes(), info["state"].tobytes()))
    return out


@pytest.mark.parametrize(
    "plant,options",
    [
        ("cartpole", {}),
        ("cartpole", {"sigma": 0.1, "process_noise": [0.0, 0.05, 0.0, 0.05], "sensor_dropout": 0.1}),
        ("pendulum-continuous", {"obs_noise": 0.05, "level": "hard"}),
        ("double-cartpole", {"sensor_delay": 2}),
    ],
)
@pytest.mark.parametrize("how", ["pickle", "deepcopy"])
def test_copies_continue_exactly_as_the_original(plant, options, how):
    env = cpsbench.make(plant, **options)
    env.reset(seed=11)
    for _ in range(9):
        _, _, term, trunc, _ = env.step(env.action_space.sample())
        if term or trunc:
            env.reset()
    twin = pickle.loads(pickle.dumps(env)) if how == "pickle" else copy.deepcopy(env)
    actions = [env.action_space.sample() for _ in range(80)]
    assert _run(env, actions) == _run(twin, actions), "the copy diverged from the original"


def test_a_copy_of_a_fresh_or_closed_env_and_a_recording_env(tmp_path):
    fresh = copy.deepcopy(cpsbench.make("cartpole"))
    fresh.reset(seed=0)
    closed = cpsbench.make("cartpole")
    closed.close()
    with pytest.raises(RuntimeError, match="closed"):
        copy.deepcopy(closed).reset(seed=0)
    rec = cpsbench.make("cartpole", record=tmp_path / "a.rrd")
    with pytest.raises(TypeError, match="record"):
        pickle.dumps(rec)
    rec.close()


def test_bad_actions_are_one_exception_type_in_env_and_vector_env():
    env = cpsbench.make("cartpole")
    env.reset(seed=0)
    vec = cpsbench.make_vec("cartpole", 2)
    vec.reset(seed=0)
    for bad in (np.nan, 2, -1, "1", 1.5):
        with pytest.raises(cpsbench.InvalidAction):
            env.step(bad)
        with pytest.raises(cpsbench.InvalidAction):
            vec.step(np.array([bad, 0]) if not isinstance(bad, str) else [bad, "0"])
    with pytest.raises(cpsbench.InvalidAction, match=r"0 to 1"):
        env.step(2)


def test_applied_action_on_a_continuous_plant_is_the_command():
    env = cpsbench.make("pendulum-continuous")
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.array([0.7], dtype=np.float32))
    assert np.allclose(info["applied_action"], [0.7])
    _, _, _, _, info = env.step(np.array([99.0], dtype=np.float32))
    assert np.allclose(info["applied_action"], [env.action_space.high[0]]), "clipped to the box"


def test_vector_infos_carry_what_single_envs_do():
    v = cpsbench.make_vec("cartpole", 3)
    _, infos = v.reset(seed=4)
    for key in ("state", "applied_action", "violated", "t", "episode_seed", "diverged"):
        assert key in infos and infos["_" + key].all(), key
    assert [int(s) for s in infos["episode_seed"]] == [cpsbench.episode_seed(4 + i, 0) for i in range(3)]
    _, _, _, _, infos = v.step(np.zeros(3, dtype=np.int64))
    assert list(infos["t"]) == [1, 1, 1]


def _single_episode(seed, action):
    env = cpsbench.make("cartpole")
    env.reset(seed=seed)
    while True:
        obs, r, term, trunc, _ = env.step(action)
        if term or trunc:
            return obs, env.reset()[0]


def test_same_step_autoreset_returns_the_next_episode_and_keeps_the_final_obs():
    v = cpsbench.make_vec("cartpole", 2, autoreset_mode=AutoresetMode.SAME_STEP)
    assert v.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP
    v.reset(seed=[3, 9])
    final, first = _single_episode(3, 0)
    for _ in range(500):
        obs, r, term, trunc, infos = v.step(np.zeros(2, dtype=np.int64))
        if term[0] or trunc[0]:
            break
    assert infos["_final_obs"][0]
    np.testing.assert_array_equal(infos["final_obs"][0], final)
    np.testing.assert_array_equal(obs[0], first)
    assert infos["t"][0] == 0


def test_disabled_autoreset_needs_a_reset_mask():
    v = cpsbench.make_vec("cartpole", 2, autoreset_mode="disabled")
    v.reset(seed=0)
    for _ in range(500):
        obs, r, term, trunc, _ = v.step(np.zeros(2, dtype=np.int64))
        if term.any():
            break
    with pytest.raises(RuntimeError, match="reset_mask"):
        v.step(np.zeros(2, dtype=np.int64))
    keep = obs.copy()
    obs, infos = v.reset(options={"reset_mask": term.copy()})
    for i in range(2):
        if term[i]:
            assert infos["t"][i] == 0
        else:
            np.testing.assert_array_equal(obs[i], keep[i])
    v.step(np.zeros(2, dtype=np.int64))
    with pytest.raises(ValueError, match="reset_mask"):
        v.reset(options={"reset_mask": [1, 0]})
    with pytest.raises(ValueError, match="autoreset_mode"):
        cpsbench.make_vec("cartpole", 2, autoreset_mode="sometimes")
