"""Frames from the native vector env and the SB3 adapter: each sub-env's frame
is the one a single env draws of the same episode, frames move with the plant,
and SB3's VecVideoRecorder records the fast path."""

import numpy as np
import pytest

import cpsbench


def test_vector_frames_equal_single_env_frames_of_the_same_episode():
    n, seed = 3, 11
    venv = cpsbench.CpsbenchVectorEnv("cartpole", n, render_mode="rgb_array", render_size=(160, 120))
    singles = [cpsbench.make("cartpole", render_mode="rgb_array", render_size=(160, 120)) for _ in range(n)]
    venv.reset(seed=seed)
    for i, e in enumerate(singles):
        e.reset(seed=seed + i)
    alive = [True] * n
    rng = np.random.default_rng(0)
    compared = 0
    for t in range(12):
        frames = venv.render()
        assert isinstance(frames, tuple) and len(frames) == n
        for i, e in enumerate(singles):
            assert frames[i].shape == (120, 160, 3) and frames[i].dtype == np.uint8
            if alive[i]:
                assert np.array_equal(frames[i], e.render()), f"sub-env {i} at step {t}"
                compared += 1
        actions = rng.integers(0, 2, n)
        _, _, term, trunc, _ = venv.step(actions)
        for i, e in enumerate(singles):
            if alive[i]:
                e.step(int(actions[i]))
                alive[i] = not (term[i] or trunc[i])
    assert compared > 2 * n
    # The frames move with the plant, and differ between sub-envs.
    later = venv.render()
    assert not np.array_equal(later[0], frames[0]) or not np.array_equal(later[1], frames[1])
    assert venv.frames([2])[0].shape == (120, 160, 3)
    with pytest.raises(IndexError):
        venv.frames([n])


def test_vector_render_modes_are_checked():
    assert cpsbench.CpsbenchVectorEnv("cartpole", 2).render() is None
    assert cpsbench.CpsbenchVectorEnv.metadata["render_modes"] == ["rgb_array"]
    with pytest.raises(RuntimeError, match="render_mode='rgb_array'"):
        cpsbench.CpsbenchVectorEnv("cartpole", 2).frames()
    with pytest.raises(ValueError, match="not a render mode"):
        cpsbench.CpsbenchVectorEnv("cartpole", 2, render_mode="human")
    with pytest.raises(ValueError):
        cpsbench.CpsbenchVectorEnv("cartpole", 2, render_mode="rgb_array", render_size=(4, 4))


def test_sb3_adapter_images_and_video_recorder(tmp_path):
    pytest.importorskip("stable_baselines3")
    pytest.importorskip("moviepy")
    from stable_baselines3.common.vec_env import VecVideoRecorder

    from cpsbench.sb3 import make_vec_env

    venv = make_vec_env("cpsbench/CartPole-v1", n_envs=2, seed=0, render_mode="rgb_array", render_size=(120, 80))
    assert venv.render_mode == "rgb_array"
    venv.reset()
    images = venv.get_images()
    assert len(images) == 2 and images[0].shape == (80, 120, 3)
    tiled = venv.render()
    assert tiled.ndim == 3 and tiled.shape[2] == 3
    rec = VecVideoRecorder(venv, str(tmp_path), record_video_trigger=lambda step: step == 0, video_length=20)
    rec.reset()
    for _ in range(25):
        rec.step(np.array([venv.action_space.sample() for _ in range(2)]))
    rec.close()
    videos = list(tmp_path.glob("*.mp4"))
    assert videos and videos[0].stat().st_size > 1000, videos
