"""Stable-Baselines3 PPO on cpsbench's CartPole, two ways:

- ``--path native`` (default): ``cpsbench.sb3.make_vec_env``, an SB3 ``VecEnv``
  on the Rust vector env (all sub-envs stepped in one call, GIL released);
- ``--path dummy``: SB3's own ``make_vec_env`` of the Gymnasium id, a
  ``DummyVecEnv`` of Python envs, exactly as SB3's docs write it.

    pip install "./python[sb3]"                 # once (from the repository root)
    python examples/python/sb3_ppo.py --steps 100000
    cpsbench eval ...                          # or evaluate with SB3's evaluate_policy, below

Tested with stable-baselines3 2.9.2, torch 2.15.0, gymnasium 1.4.0. Prints the
mean evaluation return of the trained policy over 10 episodes.
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
from stable_baselines3 import PPO
from stable_baselines3.common.env_util import make_vec_env as sb3_make_vec_env
from stable_baselines3.common.evaluation import evaluate_policy

import cpsbench  # noqa: F401  (registers cpsbench/* ids)
from cpsbench.sb3 import make_vec_env


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--env", default="cpsbench/CartPole-v1", help="a Gymnasium id or a plant name/.toml")
    ap.add_argument("--path", choices=["native", "dummy"], default="native")
    ap.add_argument("--envs", type=int, default=8, help="sub-envs")
    ap.add_argument("--steps", type=int, default=50_000, help="environment steps to train for")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--sigma", type=float, default=0.0, help="observation noise σ (the paper's eq. 1)")
    a = ap.parse_args()
    options = {"sigma": a.sigma} if a.sigma else {}
    if a.path == "native":
        venv = make_vec_env(a.env, n_envs=a.envs, seed=a.seed, **options)
    else:
        venv = sb3_make_vec_env(a.env, n_envs=a.envs, seed=a.seed, env_kwargs=options)
    model = PPO("MlpPolicy", venv, n_steps=max(16, 1024 // a.envs), seed=a.seed, verbose=0, device="cpu")
    t0 = time.perf_counter()
    model.learn(total_timesteps=a.steps)
    seconds = time.perf_counter() - t0
    eval_env = gym.make(a.env if a.env.startswith("cpsbench/") else "cpsbench/CartPole-v1", **options)
    mean, std = evaluate_policy(model, eval_env, n_eval_episodes=10, deterministic=True)
    print(
        f"{a.path}: {a.steps} steps in {seconds:.1f} s ({a.steps / seconds:.0f} steps/s); "
        f"evaluation return {mean:.1f} ± {std:.1f}"
    )


if __name__ == "__main__":
    main()
