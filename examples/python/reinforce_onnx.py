"""Bring your own agent: train a PyTorch REINFORCE policy on cpsbench's
CartPole through the Python package, export it to ONNX, and hand it to
cpsbench's evaluation protocol.

    pip install ./python torch onnx            # once (from the repository root)
    python examples/python/reinforce_onnx.py   # writes examples/python/cartpole_reinforce.onnx
    cpsbench eval --policy examples/python/cartpole_reinforce.onnx --plant cartpole \\
        --episodes 100 --noise 0,0.05,0.1
    cpsbench matrix assets/matrices/onnx-demo.toml --out results/onnx-demo   # beside mlp-64 and vqc-paper

Tested with torch 2.15.0, onnx 1.23.2, numpy 2.4.6, gymnasium 1.4.0. The policy
is a 4-64-64-2 tanh MLP whose output is logits (the ONNX contract in the README);
training uses 16 sub-envs of `cpsbench.make_vec` and one update per batch of
16 finished episodes.
"""

from __future__ import annotations

import argparse
import warnings
from pathlib import Path

import numpy as np
import torch
from torch import nn

import cpsbench


def policy(obs_dim: int, num_actions: int) -> nn.Module:
    return nn.Sequential(
        nn.Linear(obs_dim, 64), nn.Tanh(), nn.Linear(64, 64), nn.Tanh(), nn.Linear(64, num_actions)
    )


def train(updates: int, num_envs: int, seed: int) -> nn.Module:
    torch.manual_seed(seed)
    envs = cpsbench.make_vec("cartpole", num_envs=num_envs)
    net = policy(envs.single_observation_space.shape[0], int(envs.single_action_space.n))
    opt = torch.optim.Adam(net.parameters(), lr=3e-3)
    obs, _ = envs.reset(seed=seed)
    gen = torch.Generator().manual_seed(seed)
    for update in range(updates):
        # One episode from every sub-env; NEXT_STEP autoreset means a finished
        # sub-env's next step is its reset, which we skip.
        logps = [[] for _ in range(num_envs)]
        rewards = [[] for _ in range(num_envs)]
        finished = np.zeros(num_envs, dtype=bool)
        while not finished.all():
            logits = net(torch.from_numpy(obs))
            dist = torch.distributions.Categorical(logits=logits)
            a = torch.multinomial(dist.probs, 1, generator=gen).squeeze(1)
            lp = dist.log_prob(a)
            obs, r, term, trunc, _ = envs.step(a.numpy())
            for i in np.flatnonzero(~finished):
                logps[i].append(lp[i])
                rewards[i].append(float(r[i]))
            finished |= term | trunc
        # Sub-envs that ended first take one more step (their reset) before the next batch.
        obs, *_ = envs.step(np.zeros(num_envs, dtype=np.int64))
        returns, terms = [], []
        for lp_i, r_i in zip(logps, rewards):
            g = np.cumsum(np.asarray(r_i)[::-1])[::-1].copy()  # reward-to-go, γ = 1
            returns.append(torch.as_tensor(g, dtype=torch.float32))
            terms.append(torch.stack(lp_i))
        g = torch.cat(returns)
        adv = (g - g.mean()) / (g.std() + 1e-8)
        loss = -(torch.cat(terms) * adv).sum() / num_envs
        opt.zero_grad()
        loss.backward()
        opt.step()
        if update % 10 == 0 or update == updates - 1:
            mean_len = np.mean([len(r) for r in rewards])
            print(f"update {update:4d}: mean episode return {mean_len:6.1f}", flush=True)
    return net


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--updates", type=int, default=120, help="policy updates (16 episodes each)")
    ap.add_argument("--envs", type=int, default=16, help="sub-envs of the vector env")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default=str(Path(__file__).with_name("cartpole_reinforce.onnx")))
    a = ap.parse_args()
    net = train(a.updates, a.envs, a.seed).eval()
    # The TorchScript exporter needs no extra package (the dynamo one needs onnxscript).
    warnings.filterwarnings("ignore", category=DeprecationWarning, module="torch.onnx")
    torch.onnx.export(
        net,
        (torch.zeros(1, 4),),
        a.out,
        input_names=["obs"],
        output_names=["logits"],
        dynamic_axes={"obs": {0: "batch"}, "logits": {0: "batch"}},
        dynamo=False,
    )
    print(f"wrote {a.out}: evaluate it with\n  cpsbench eval --policy {a.out} --plant cartpole --episodes 100")
    # PyTorch's own probabilities on a few observations, to compare with `cpsbench act`.
    with torch.no_grad():
        x = torch.tensor([[0.0, 0.0, 0.05, 0.0], [0.1, -0.2, -0.03, 0.4]])
        print("torch probabilities:", torch.softmax(net(x), dim=1).numpy().round(6).tolist())


if __name__ == "__main__":
    main()
