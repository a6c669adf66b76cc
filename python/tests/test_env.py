"""The Gymnasium env: registration, check_env, seeding, info, options and errors."""

from __future__ import annotations

import csv
import subprocess
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import cpsbench
from conftest import plants_and_backends


def test_every_builtin_plant_is_registered_and_makes():
    ids = cpsbench.ids()
    assert "cpsbench/CartPole-v1" in ids and ids["cpsbench/CartPole-v1"] == "cartpole"
    assert len(ids) == len(cpsbench.builtin_plants())
    for env_id in ids:
        env = gym.make(env_id)
        obs, info = env.reset(seed=0)
        assert obs.dtype == np.float32 and obs.shape == env.observation_space.shape
        continuous = cpsbench.plant_info(ids[env_id])["action_box"] is not None
        want = gym.spaces.Box if continuous else gym.spaces.Discrete
        assert isinstance(env.action_space, want), env_id
        env.close()
    # Gymnasium's continuous ids name the continuous plants.
    assert ids["cpsbench/Pendulum-v1"] == "pendulum-continuous"
    assert ids["cpsbench/MountainCarContinuous-v0"] == "mountain-car-continuous"


# Gymnasium's checker recommends a [-1, 1] action box; it says the same of its own
# Pendulum-v1 (see test_continuous.py), so that one recommendation is expected.
BOX_ADVICE = "recommend using a symmetric and normalized space"


@pytest.mark.parametrize("plant,backend", plants_and_backends())
def test_check_env_warns_no_more_than_for_gymnasiums_own_cartpole(plant, backend):
    # Through gymnasium.make, so check_env also tries every render mode.
    env_id = f"cpsbench/{cpsbench.plant_info(plant)['id']}"
    env = gym.make(env_id, backend=backend, render_mode="rgb_array").unwrapped
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env)
    # Gymnasium's CartPole-v1 declares unbounded velocities as ±inf, as cpsbench
    # does, and check_env warns of them; any other warning is ours.
    assert ours_only(caught) == []


def ours_only(caught) -> list[str]:
    """Warnings Gymnasium's own CartPole-v1 does not get (nor the Box advice)."""
    theirs = gymnasium_cartpole_warnings()
    return [str(w.message) for w in caught if str(w.message) not in theirs and BOX_ADVICE not in str(w.message)]


def gymnasium_cartpole_warnings() -> set[str]:
    """What check_env says of Gymnasium's own CartPole-v1."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(gym.make("CartPole-v1").unwrapped, skip_render_check=True)
    return {str(w.message) for w in caught}


@pytest.mark.parametrize("plant,backend", plants_and_backends())
def test_observations_stay_inside_the_space_under_random_actions(plant, backend):
    env = cpsbench.make(plant, backend)
    env.action_space.seed(3)
    obs, _ = env.reset(seed=3)
    for _ in range(1500):
        assert env.observation_space.contains(obs), (plant, obs)
        obs, r, term, trunc, _ = env.step(env.action_space.sample())
        assert np.isfinite(r)
        if term or trunc:
            obs, _ = env.reset()


def test_gymnasium_make_passes_options_and_noise_widens_the_space():
    env = gym.make("cpsbench/CartPole-v1", sigma=0.05, horizon=20)
    assert env.unwrapped.horizon == 20
    assert np.all(env.observation_space.high == np.inf), "σ > 0 can carry any reading past a bound"
    plain = gym.make("cpsbench/CartPole-v1")
    assert plain.observation_space.high[0] == np.float32(4.8)
    obs, info = env.reset(seed=1)
    assert not np.allclose(obs, info["state"].astype(np.float32)), "σ noise is applied"
    steps = 0
    while True:
        obs, _, term, trunc, _ = env.step(0 if steps % 2 else 1)
        steps += 1
        if term or trunc:
            break
    assert trunc and steps == 20


def test_same_seed_same_episode_and_reset_without_seed_continues():
    env = cpsbench.make("double-cartpole")

    def run(seed=None):
        obs, info = env.reset(seed=seed)
        out = [obs]
        for t in range(30):
            obs, _, term, trunc, _ = env.step(t % 3)
            out.append(obs)
            if term or trunc:
                break
        return np.concatenate(out), info["episode_seed"]

    a, sa = run(5)
    b, sb = run()
    c, sc = run()
    a2, sa2 = run(5)
    b2, _ = run()
    np.testing.assert_array_equal(a, a2)
    np.testing.assert_array_equal(b, b2)
    assert sa == sa2 and len({sa, sb, sc}) == 3
    assert not np.array_equal(a, b)
    assert sa == cpsbench.episode_seed(5, 0) and sb == cpsbench.episode_seed(5, 1)


def test_info_has_the_true_state_and_the_applied_action_after_faults():
    env = cpsbench.make("cartpole", actuator_dropout=1.0)
    _, info = env.reset(seed=0)
    assert info["state"].dtype == np.float64 and info["state"].shape == (4,)
    _, _, _, _, info = env.step(1)
    # Every command is dropped; CartPole has no zero-force action, so the
    # fallback is action 0 (push left).
    assert info["applied_action"] == 0 and info["levels"][0] == -10.0
    assert info["t"] == 1 and info["diverged"] is False and info["violated"] is False


def test_faults_disturbances_perturbations_and_levels_are_options():
    bias = {"kind": "sensor-bias", "obs": "theta", "value": 0.02, "onset": 3}
    env = cpsbench.make("cartpole", backend="reference", faults=[bias])
    obs, info = env.reset(seed=4)
    for t in range(1, 8):
        obs, _, term, trunc, info = env.step(t % 2)
        # The observation is float32; the bias is exact before the cast.
        want = info["state"][2] + (0.02 if t >= 3 else 0.0)
        assert obs[2] == np.float32(want), t
    kicked = cpsbench.make(
        "cartpole",
        disturbances=[{"kind": "impulse", "body": "pole", "at": 0, "impulse": [0.5, 0.0]}],
        perturbations={"param": "bodies.pole.mass", "dist": "uniform", "low": 0.05, "high": 0.3},
    )
    calm = cpsbench.make("cartpole")
    for e in (kicked, calm):
        e.reset(seed=1, options={"state": [0.0, 0.0, 0.0, 0.0]})
    _, _, _, _, ki = kicked.step(0)
    _, _, _, _, ci = calm.step(0)
    assert ki["state"][3] > ci["state"][3] + 0.5, (ki["state"], ci["state"])
    hard = cpsbench.make("cartpole", level="hard")
    hard.reset(seed=0)
    hard.step(0)
    # A value-changing sensor fault widens the space it can push a reading out of.
    biased = cpsbench.make("pendulum", level="hard", faults={"kind": "sensor-bias", "value": 2.0})
    assert (biased.observation_space.high >= np.finfo(np.float32).max).all()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(biased, skip_render_check=True)
    assert ours_only(caught) == []


def test_reset_from_a_given_state():
    env = cpsbench.make("cartpole")
    obs, info = env.reset(seed=0, options={"state": [0.1, 0.0, -0.05, 0.0]})
    # rapier holds the state in f32
    np.testing.assert_allclose(info["state"], [0.1, 0.0, -0.05, 0.0], rtol=0, atol=1e-8)
    with pytest.raises(ValueError, match="expected 4 values"):
        env.reset(options={"state": [0.1]})
    with pytest.raises(ValueError, match="finite"):
        env.reset(options={"state": [np.nan, 0, 0, 0]})
    with pytest.raises(ValueError, match="unknown keys"):
        env.reset(options={"x0": [0, 0, 0, 0]})


def test_a_user_plant_file_by_path(tmp_path):
    from conftest import REPO

    src = (REPO / "envs" / "cartpole.toml").read_text()
    path = tmp_path / "my-cartpole.toml"
    path.write_text(src.replace('name = "cartpole"', 'name = "my-cartpole"').replace("horizon = 500", "horizon = 7"))
    env = cpsbench.make(str(path))
    assert env.horizon == 7 and env.plant_info["name"] == "my-cartpole"
    env.reset(seed=0)
    for _ in range(7):
        *_, term, trunc, _ = env.step(0)
    assert trunc or term


@pytest.mark.parametrize(
    "kwargs,match",
    [
        ({"sigma": float("nan")}, "sigma: must be a finite number"),
        ({"sigma": -0.1}, "sigma"),
        ({"sigma": "big"}, "sigma: expected a number"),
        ({"sensor_delay": -1}, "sensor_delay"),
        ({"sensor_delay": 10**9}, "sensor_delay"),
        ({"process_noise": [0.1, 0.2, 0.3]}, "process_noise"),
        ({"obs_noise": [float("inf")]}, "obs_noise: must be a finite number"),
        ({"sensor_dropout": 1.5}, "sensor_dropout"),
        ({"dropout_fallback": "random"}, "dropout_fallback"),
        ({"horizon": 0}, "horizon"),
        ({"horizon": 10**12}, "horizon"),
        ({"noize": 0.1}, "unknown option 'noize'"),
        ({"backend": "mujoco"}, "backend: `mujoco` is not a backend"),
        ({"level": "brutal"}, "unknown level `brutal`"),
        ({"level": 3}, "level: expected a level name"),
        ({"faults": [{"kind": "sensor-bais"}]}, "unknown variant `sensor-bais`"),
        ({"faults": ["sensor-bias"]}, "faults: expected a dict"),
        ({"faults": {"kind": "sensor-bias", "obs": "angle", "value": 1.0}}, "unknown observation `angle`"),
        ({"disturbances": {"kind": "impulse", "body": "wheel", "impulse": [1.0, 0.0]}}, "unknown body `wheel`"),
        ({"perturbations": {"param": "bodies.pole.mass", "value": -1.0}}, "must be > 0"),
    ],
)
def test_bad_options_are_clear_errors(kwargs, match):
    with pytest.raises((ValueError, TypeError), match=match):
        cpsbench.make("cartpole", **kwargs)


def test_bad_plants_are_clear_errors(tmp_path):
    with pytest.raises(ValueError, match="unknown plant `nope`; available plants"):
        cpsbench.make("nope")
    with pytest.raises(ValueError, match="does not exist"):
        cpsbench.make(str(tmp_path / "missing.toml"))
    bad = tmp_path / "bad.toml"
    bad.write_text('[plant]\nname = "bad"\n')
    with pytest.raises(ValueError, match="bad.toml"):
        cpsbench.make(str(bad))
    with pytest.raises(ValueError, match="no reference model"):
        cpsbench.make("quadrotor-2d", "reference")


def test_bad_actions_and_order():
    env = cpsbench.make("cartpole")
    with pytest.raises(gym.error.ResetNeeded):
        env.step(0)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="out of range"):
        env.step(2)
    with pytest.raises(ValueError, match="out of range"):
        env.step(-1)
    with pytest.raises(gym.error.InvalidAction):
        env.step(0.5)
    with pytest.raises(gym.error.InvalidAction):
        env.step(True)
    env.step(np.int64(1))
    env.step(np.array(0))
    while True:
        *_, term, trunc, _ = env.step(1)
        if term or trunc:
            break
    with pytest.raises(gym.error.ResetNeeded):
        env.step(0)
    with pytest.raises(ValueError, match="seed"):
        env.reset(seed=-1)


def test_an_episode_equals_the_command_line_rollout(tmp_path, cpsbench_bin):
    """The same plant, seed, faults and actions give the same numbers as `cpsbench rollout`."""
    actions = [(t * 5 + 1) % 3 % 2 for t in range(80)]
    script = tmp_path / "actions.txt"
    script.write_text("\n".join(map(str, actions)) + "\n")
    dump = tmp_path / "dump.csv"
    subprocess.run(
        [
            str(cpsbench_bin), "rollout", "--plant", "cartpole", "--policy", f"scripted:{script}",
            "--seed", "11", "--episodes", "1", "--noise", "0.03", "--sensor-delay", "1",
            "--dump", str(dump),
        ],
        check=True,
        capture_output=True,
    )
    rows = list(csv.DictReader(dump.open()))
    env = cpsbench.make("cartpole", sigma=0.03, sensor_delay=1)
    obs, info = env.reset(seed=11)
    names = env.plant_info["obs_names"]
    states = env.plant_info["state_names"]
    for t, row in enumerate(rows):
        np.testing.assert_array_equal(obs, np.array([float(row[f"obs_{n}"]) for n in names], dtype=np.float32))
        np.testing.assert_array_equal(info["state"], [float(row[f"true_{n}"]) for n in states])
        if t == len(rows) - 1:
            break
        obs, reward, term, trunc, info = env.step(actions[t])
        nxt = rows[t + 1]
        assert reward == float(nxt["reward"]) and term == (nxt["terminated"] == "true")
