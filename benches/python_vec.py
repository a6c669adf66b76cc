"""Vector-env throughput, side by side: cpsbench (rapier and reference backends,
and its Stable-Baselines3 adapter) against Gymnasium's CartPole-v1 (SyncVectorEnv,
and its own NumPy-vectorised CartPole, ``vectorization_mode="vector_entry_point"``),
SB3's DummyVecEnv, and EnvPool's CartPole-v1; then SB3 PPO end to end on each path.

    target/python-venv/bin/python -m pip install envpool   # optional peer
    target/python-venv/bin/python benches/python_vec.py    # writes results/python_vec/

Every peer runs in this one process on the same machine, one after another,
with the same pre-drawn random actions; each figure is environment steps per
second (sub-env steps, autoresets included) over at least `--seconds` of
stepping after a warm-up. Thread counts: cpsbench and EnvPool use every core
(`os.cpu_count()`); SyncVectorEnv is single-threaded by design.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import platform
import sys
import time
from pathlib import Path

import gymnasium as gym
import numpy as np

import cpsbench


def measure(make, n: int, seconds: float) -> float:
    """Steps per second of the vector env `make()` with `n` sub-envs."""
    envs = make()
    rng = np.random.default_rng(0)
    actions = rng.integers(0, 2, size=(1024, n))
    if hasattr(envs, "step_async"):  # an SB3 VecEnv: seed() then reset()
        envs.seed(0)
        envs.reset()
    else:
        envs.reset(seed=0)
    for i in range(20):  # warm-up: caches, thread pools, first autoresets
        envs.step(actions[i % 1024])
    steps = 0
    start = time.perf_counter()
    while True:
        for _ in range(50):
            envs.step(actions[steps % 1024])
            steps += 1
        elapsed = time.perf_counter() - start
        if elapsed >= seconds:
            break
    envs.close()
    return steps * n / elapsed


def peers(threads: int):
    """(name, factory(n)) for every peer that is installed."""
    out = [
        ("cpsbench rapier", lambda n: lambda: cpsbench.make_vec("cartpole", n, "rapier", threads=threads)),
        ("cpsbench reference", lambda n: lambda: cpsbench.make_vec("cartpole", n, "reference", threads=threads)),
        (
            "gymnasium SyncVectorEnv",
            lambda n: lambda: gym.make_vec("CartPole-v1", num_envs=n, vectorization_mode="sync"),
        ),
        (
            "gymnasium vectorised CartPole",
            lambda n: lambda: gym.make_vec("CartPole-v1", num_envs=n, vectorization_mode="vector_entry_point"),
        ),
    ]
    try:
        from stable_baselines3.common.vec_env import DummyVecEnv

        from cpsbench.sb3 import make_vec_env

        out.append(
            (
                "cpsbench SB3 adapter",
                lambda n: lambda: make_vec_env("cartpole", n, monitor=False, threads=threads),
            )
        )
        out.append(
            (
                "SB3 DummyVecEnv (gymnasium)",
                lambda n: lambda: DummyVecEnv([lambda: gym.make("CartPole-v1")] * n),
            )
        )
    except ImportError:
        print("stable-baselines3 is not installed: its columns are left out", file=sys.stderr)
    try:
        import envpool

        out.append(
            (
                "envpool",
                lambda n: lambda: envpool.make_gymnasium(
                    "CartPole-v1", num_envs=n, batch_size=n, num_threads=min(threads, n)
                ),
            )
        )
    except ImportError:
        print("envpool is not installed: its column is left out (pip install envpool)", file=sys.stderr)
    return out


def ppo_steps_per_second(path: str, n: int, steps: int, threads: int, batch: int = 64, epochs: int = 10) -> float:
    """SB3 PPO, end to end (rollouts and updates), on one path; steps per second."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.env_util import make_vec_env as sb3_make_vec_env

    from cpsbench.sb3 import make_vec_env

    if path == "cpsbench SB3 adapter":
        venv = make_vec_env("cartpole", n, seed=0, threads=threads)
    elif path == "SB3 DummyVecEnv (cpsbench)":
        venv = sb3_make_vec_env("cpsbench/CartPole-v1", n_envs=n, seed=0)
    else:
        venv = sb3_make_vec_env("CartPole-v1", n_envs=n, seed=0)
    n_steps = max(16, 2048 // n)
    model = PPO(
        "MlpPolicy", venv, n_steps=n_steps, batch_size=min(batch, n * n_steps), n_epochs=epochs, seed=0, device="cpu"
    )
    model.learn(n * model.n_steps)  # warm-up: one rollout and update
    start = time.perf_counter()
    model.learn(steps, reset_num_timesteps=False)
    return steps / (time.perf_counter() - start)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sizes", default="1,16,64,256", help="numbers of sub-envs, comma-separated")
    ap.add_argument("--seconds", type=float, default=2.0, help="stepping time per measurement")
    ap.add_argument("--ppo-steps", type=int, default=40_000, help="SB3 PPO steps per path (0: skip)")
    ap.add_argument("--ppo-envs", type=int, default=8, help="sub-envs for SB3 PPO")
    ap.add_argument("--ppo-batch", type=int, default=64, help="PPO minibatch size (SB3's default 64)")
    ap.add_argument("--ppo-epochs", type=int, default=10, help="PPO epochs per update (SB3's default 10)")
    ap.add_argument("--out", default="results/python_vec", help="folder for table.md, steps_per_second.csv, meta.json")
    a = ap.parse_args()
    sizes = [int(s) for s in a.sizes.split(",")]
    threads = os.cpu_count() or 1
    table: dict[str, dict[int, float]] = {}
    for name, factory in peers(threads):
        table[name] = {}
        for n in sizes:
            sps = measure(factory(n), n, a.seconds)
            table[name][n] = sps
            print(f"{name:>24}  n={n:<4} {sps:>12,.0f} steps/s", flush=True)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    with (out / "steps_per_second.csv").open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["peer", *[f"n={n}" for n in sizes]])
        for name, row in table.items():
            w.writerow([name, *[f"{row[n]:.0f}" for n in sizes]])
    base = table["cpsbench rapier"]
    lines = ["| vector env (CartPole, random actions) | " + " | ".join(f"{n} envs" for n in sizes) + " |"]
    lines.append("|---|" + "--:|" * len(sizes))
    for name, row in table.items():
        lines.append(f"| {name} | " + " | ".join(f"{row[n]:,.0f}" for n in sizes) + " |")
    for peer in ("gymnasium SyncVectorEnv", "gymnasium vectorised CartPole", "SB3 DummyVecEnv (gymnasium)", "envpool"):
        if peer in table:
            lines.append(
                f"| cpsbench rapier ÷ {peer} | "
                + " | ".join(f"{base[n] / table[peer][n]:.2f}×" for n in sizes)
                + " |"
            )
    if a.ppo_steps > 0 and "cpsbench SB3 adapter" in table:
        paths = ["cpsbench SB3 adapter", "SB3 DummyVecEnv (cpsbench)", "SB3 DummyVecEnv (gymnasium)"]
        # One stepping thread: torch uses the cores, and a second stepping thread competes with it
        # (measured: 1,335 steps/s with 2 threads against 1,719 with 1 on this 2-core machine).
        ppo = {p: ppo_steps_per_second(p, a.ppo_envs, a.ppo_steps, 1, a.ppo_batch, a.ppo_epochs) for p in paths}
        for p, v in ppo.items():
            print(f"{'SB3 PPO on ' + p:>40}  {v:>10,.0f} steps/s", flush=True)
        lines += [
            "",
            f"| SB3 PPO end to end ({a.ppo_envs} envs, {a.ppo_steps} steps, minibatch {a.ppo_batch}, {a.ppo_epochs} epochs, CPU) | steps/s | ÷ DummyVecEnv (gymnasium) |",
            "|---|--:|--:|",
        ]
        for p, v in ppo.items():
            lines.append(f"| {p} | {v:,.0f} | {v / ppo[paths[2]]:.2f}× |")
        with (out / "ppo_steps_per_second.csv").open("w", newline="") as f:
            w = csv.writer(f)
            w.writerow(["path", "steps_per_second"])
            for p, v in ppo.items():
                w.writerow([p, f"{v:.0f}"])
    md = "\n".join(lines) + "\n"
    (out / "table.md").write_text(md)
    meta = {
        "command": "python benches/python_vec.py " + " ".join(sys.argv[1:]),
        "cpu_count": threads,
        "machine": platform.machine(),
        "python": platform.python_version(),
        "gymnasium": gym.__version__,
        "numpy": np.__version__,
        "cpsbench": cpsbench.__version__,
        "seconds_per_measurement": a.seconds,
        "ppo_steps": a.ppo_steps,
        "ppo_envs": a.ppo_envs,
        "ppo_batch": a.ppo_batch,
        "ppo_epochs": a.ppo_epochs,
    }
    for mod in ("stable_baselines3", "torch"):
        try:
            meta[mod] = __import__(mod).__version__
        except ImportError:
            pass
    try:
        import envpool

        meta["envpool"] = envpool.__version__
    except ImportError:
        pass
    (out / "meta.json").write_text(json.dumps(meta, indent=2) + "\n")
    print()
    print(md)


if __name__ == "__main__":
    main()
