"""The field's standard algorithms as cpsbench baselines: Stable-Baselines3 PPO on
every plant, DQN on the discrete ones, SAC on the continuous ones, trained
through cpsbench's SB3 adapter (the Rust vector env), exported to ONNX and
scored by the evaluation protocol with ``cpsbench score``.

    pip install "./python[sb3]" onnx                # once (from the repository root)
    python examples/python/sb3_baselines.py --out results/sb3          # resumable
    python examples/python/sb3_baselines.py --out /tmp/t --budget 0.01 --plants cartpole --seeds 0

Writes ``OUT/models/<plant>/<algo>_s<seed>.onnx`` (one per trained model; an
existing file is kept, so a killed run resumes where it stopped),
``OUT/train.csv`` (wall time and steps per model), and ``OUT/scores_none.csv``,
``OUT/scores_hard.csv`` and ``OUT/table.md`` from ``cpsbench score``.

Hyper-parameters: PPO on the discrete plants follows RL Baselines3 Zoo's
``ppo.yml`` entry for CartPole-v1 (8 envs, n_steps 32, batch 256, GAE λ 0.8,
γ 0.98, 20 epochs, lr 1e-3, clip 0.2); on the continuous plants SB3's defaults
with 8 envs; DQN follows the zoo's CartPole-v1 entry (lr 2.3e-3, batch 64,
buffer 1e5, learning_starts 1000, γ 0.99, target update 10, train_freq 256,
gradient_steps 128, exploration 0.16 → 0.04, net [256, 256]); SAC uses SB3's
defaults. Changed from the zoo: no observation normalisation (the exported
model must be the whole policy), and one budget per algorithm for every plant
(``--budget`` scales it): PPO 100k steps, DQN 50k, SAC 20k.
Tested with stable-baselines3 2.9.2, torch 2.15.0, onnx 1.23.2.
"""

from __future__ import annotations

import argparse
import csv
import os
import subprocess
import sys
import time
from pathlib import Path

import torch
from stable_baselines3 import DQN, PPO, SAC
from torch import nn

import cpsbench
from cpsbench.sb3 import make_vec_env

ROOT = Path(__file__).resolve().parents[2]
BUDGET = {"ppo": 100_000, "dqn": 50_000, "sac": 20_000}


class PPOLogits(nn.Module):
    """A PPO policy's logits (discrete) or mean command (continuous)."""

    def __init__(self, policy) -> None:
        super().__init__()
        self.policy = policy

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        features = self.policy.extract_features(obs, self.policy.pi_features_extractor)
        return self.policy.action_net(self.policy.mlp_extractor.forward_actor(features))


class DQNValues(nn.Module):
    """A DQN's Q-values: the greedy action is their argmax, as of logits."""

    def __init__(self, policy) -> None:
        super().__init__()
        self.q = policy.q_net

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return self.q(obs)


class SACCommand(nn.Module):
    """A SAC actor's deterministic command, rescaled from [-1, 1] to the plant's box."""

    def __init__(self, policy, low, high) -> None:
        super().__init__()
        self.actor = policy.actor
        self.register_buffer("low", torch.tensor(low, dtype=torch.float32))
        self.register_buffer("high", torch.tensor(high, dtype=torch.float32))

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        mean, _, _ = self.actor.get_action_dist_params(obs)
        return self.low + (torch.tanh(mean) + 1.0) * 0.5 * (self.high - self.low)


def train(plant: str, algo: str, seed: int, steps: int):
    continuous = cpsbench.plant_info(plant)["action_box"] is not None
    if algo == "ppo":
        venv = make_vec_env(plant, n_envs=8, seed=seed, threads=1)
        kw = {} if continuous else dict(
            n_steps=32, batch_size=256, gae_lambda=0.8, gamma=0.98, n_epochs=20, learning_rate=1e-3
        )
        model = PPO("MlpPolicy", venv, seed=seed, device="cpu", **kw)
        net = PPOLogits(model.policy)
    elif algo == "dqn":
        venv = make_vec_env(plant, n_envs=1, seed=seed, threads=1)
        model = DQN(
            "MlpPolicy", venv, seed=seed, device="cpu", learning_rate=2.3e-3, batch_size=64,
            buffer_size=100_000, learning_starts=min(1000, steps // 2), gamma=0.99,
            target_update_interval=10, train_freq=256, gradient_steps=128,
            exploration_fraction=0.16, exploration_final_eps=0.04, policy_kwargs={"net_arch": [256, 256]},
        )
        net = DQNValues(model.policy)
    else:
        venv = make_vec_env(plant, n_envs=1, seed=seed, threads=1)
        model = SAC("MlpPolicy", venv, seed=seed, device="cpu", learning_starts=min(1000, steps // 2))
        low, high = cpsbench.plant_info(plant)["action_box"]
        net = SACCommand(model.policy, low, high)
    model.learn(total_timesteps=steps)
    return net.eval(), venv.observation_space.shape[0]


def export(net: nn.Module, obs_dim: int, path: Path) -> None:
    tmp = path.with_suffix(".onnx.tmp")
    torch.onnx.export(
        net, (torch.zeros(1, obs_dim),), str(tmp), input_names=["obs"], output_names=["logits"],
        dynamic_axes={"obs": {0: "batch"}, "logits": {0: "batch"}}, opset_version=17, dynamo=False,
    )
    os.replace(tmp, path)  # atomic: a killed run leaves no half-written model


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default="results/sb3")
    ap.add_argument("--plants", default="all", help="comma-separated plant names, or all")
    ap.add_argument("--seeds", default="0,1,2")
    ap.add_argument("--algos", default="ppo,dqn,sac")
    ap.add_argument("--budget", type=float, default=1.0, help="scales every algorithm's training steps")
    a = ap.parse_args()
    out = Path(a.out)
    plants = cpsbench.builtin_plants() if a.plants == "all" else a.plants.split(",")
    seeds = [int(s) for s in a.seeds.split(",")]
    log = out / "train.csv"
    out.mkdir(parents=True, exist_ok=True)
    new = not log.exists()
    with log.open("a", newline="") as f:
        w = csv.writer(f)
        if new:
            w.writerow(["plant", "algo", "seed", "steps", "seconds"])
        for plant in plants:
            continuous = cpsbench.plant_info(plant)["action_box"] is not None
            for algo in a.algos.split(","):
                if (algo == "dqn" and continuous) or (algo == "sac" and not continuous):
                    continue
                for seed in seeds:
                    path = out / "models" / plant / f"{algo}_s{seed}.onnx"
                    if path.exists():
                        continue
                    path.parent.mkdir(parents=True, exist_ok=True)
                    steps = max(64, int(BUDGET[algo] * a.budget))
                    t0 = time.perf_counter()
                    net, obs_dim = train(plant, algo, seed, steps)
                    export(net, obs_dim, path)
                    seconds = time.perf_counter() - t0
                    w.writerow([plant, algo, seed, steps, f"{seconds:.1f}"])
                    f.flush()
                    print(f"{plant} {algo} s{seed}: {steps} steps in {seconds:.1f} s", flush=True)
    binary = os.environ.get("CPSBENCH_BIN", str(ROOT / "target" / "release" / "cpsbench"))
    table = []
    for level in ("none", "hard"):
        args = [binary, "score", str(out / "models"), "--csv", str(out / f"scores_{level}.csv")]
        if level != "none":
            args += ["--level", level]
        r = subprocess.run(args, capture_output=True, text=True)
        if r.returncode != 0:
            sys.exit(f"cpsbench score failed: {r.stderr}")
        table.append(f"### level {level}\n\n" + "\n".join(l for l in r.stdout.splitlines() if not l.startswith("wrote ")))
    (out / "table.md").write_text("\n\n".join(table) + "\n")
    print("\n\n".join(table))


if __name__ == "__main__":
    main()
