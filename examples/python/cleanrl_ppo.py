"""A CleanRL-style PPO (one file, no framework) on cpsbench's native vector env.

The loop is CleanRL's ``ppo.py`` for discrete actions, written for Gymnasium
1.x vector envs: ``gymnasium.make_vec(id, n, vectorization_mode="vector_entry_point")``
gives cpsbench's Rust vector env, and Gymnasium's vector ``RecordEpisodeStatistics``
reports episode returns. Autoreset is ``NEXT_STEP``: the step after an episode
ends returns the reset observation (its action ignored, reward 0), so that step
is no transition and is masked out of the advantages and the loss.

    pip install ./python torch                 # once (from the repository root)
    python examples/python/cleanrl_ppo.py --steps 200000

Tested with torch 2.15.0, gymnasium 1.4.0, numpy 2.4.6.
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import numpy as np
import torch
from torch import nn
from torch.distributions import Categorical

import cpsbench  # noqa: F401  (registers cpsbench/* ids)


def layer(i: int, o: int, std: float = 2**0.5) -> nn.Linear:
    lin = nn.Linear(i, o)
    nn.init.orthogonal_(lin.weight, std)
    nn.init.constant_(lin.bias, 0.0)
    return lin


class Agent(nn.Module):
    def __init__(self, obs_dim: int, n_actions: int) -> None:
        super().__init__()
        self.critic = nn.Sequential(layer(obs_dim, 64), nn.Tanh(), layer(64, 64), nn.Tanh(), layer(64, 1, 1.0))
        self.actor = nn.Sequential(
            layer(obs_dim, 64), nn.Tanh(), layer(64, 64), nn.Tanh(), layer(64, n_actions, 0.01)
        )

    def value(self, x: torch.Tensor) -> torch.Tensor:
        return self.critic(x).squeeze(-1)

    def act(self, x: torch.Tensor, action: torch.Tensor | None = None):
        dist = Categorical(logits=self.actor(x))
        if action is None:
            action = dist.sample()
        return action, dist.log_prob(action), dist.entropy(), self.value(x)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--env", default="cpsbench/CartPole-v1")
    ap.add_argument("--envs", type=int, default=8)
    ap.add_argument("--rollout", type=int, default=128, help="steps per sub-env per update")
    ap.add_argument("--steps", type=int, default=100_000, help="total environment steps")
    ap.add_argument("--seed", type=int, default=1)
    a = ap.parse_args()
    gamma, lam, clip, epochs, minibatches, lr = 0.99, 0.95, 0.2, 4, 4, 2.5e-4
    torch.manual_seed(a.seed)

    envs = gym.make_vec(a.env, a.envs, vectorization_mode="vector_entry_point")
    envs = gym.wrappers.vector.RecordEpisodeStatistics(envs)
    obs_dim = envs.single_observation_space.shape[0]
    agent = Agent(obs_dim, envs.single_action_space.n)
    opt = torch.optim.Adam(agent.parameters(), lr=lr, eps=1e-5)

    T, N = a.rollout, a.envs
    obs_b = torch.zeros((T, N, obs_dim))
    act_b = torch.zeros((T, N), dtype=torch.long)
    logp_b, rew_b, done_b, val_b, real_b = (torch.zeros((T, N)) for _ in range(5))

    next_obs = torch.tensor(envs.reset(seed=a.seed)[0])
    next_done = torch.zeros(N)
    # A sub-env whose episode ended at the previous step autoresets now: no transition.
    autoreset = torch.zeros(N, dtype=torch.bool)
    returns: list[float] = []
    t0, steps = time.perf_counter(), 0
    for update in range(max(1, a.steps // (T * N))):
        for t in range(T):
            obs_b[t], done_b[t], real_b[t] = next_obs, next_done, (~autoreset).float()
            with torch.no_grad():
                action, logp, _, value = agent.act(next_obs)
            act_b[t], logp_b[t], val_b[t] = action, logp, value
            o, r, term, trunc, info = envs.step(action.numpy())
            rew_b[t] = torch.tensor(r, dtype=torch.float32)
            ended = np.logical_or(term, trunc)
            autoreset = torch.tensor(ended)
            next_obs, next_done = torch.tensor(o), torch.tensor(term, dtype=torch.float32)
            if "episode" in info:
                returns.extend(info["episode"]["r"][info["_episode"]].tolist())
            steps += N
        with torch.no_grad():
            next_value = agent.value(next_obs)
            adv = torch.zeros((T, N))
            last = torch.zeros(N)
            for t in reversed(range(T)):
                nv = next_value if t == T - 1 else val_b[t + 1]
                nonterminal = 1.0 - (next_done if t == T - 1 else done_b[t + 1])
                # The step before an autoreset bootstraps from nothing past its own end.
                cut = real_b[t + 1] if t < T - 1 else torch.ones(N)
                delta = rew_b[t] + gamma * nv * nonterminal * cut - val_b[t]
                last = delta + gamma * lam * nonterminal * cut * last
                adv[t] = last
            ret = adv + val_b
        keep = real_b.reshape(-1) > 0
        b_obs, b_act = obs_b.reshape(-1, obs_dim)[keep], act_b.reshape(-1)[keep]
        b_logp, b_adv, b_ret = logp_b.reshape(-1)[keep], adv.reshape(-1)[keep], ret.reshape(-1)[keep]
        idx = np.arange(len(b_obs))
        for _ in range(epochs):
            np.random.shuffle(idx)
            for mb in np.array_split(idx, minibatches):
                _, logp, ent, v = agent.act(b_obs[mb], b_act[mb])
                ratio = (logp - b_logp[mb]).exp()
                mb_adv = (b_adv[mb] - b_adv[mb].mean()) / (b_adv[mb].std() + 1e-8)
                pg = torch.max(-mb_adv * ratio, -mb_adv * ratio.clamp(1 - clip, 1 + clip)).mean()
                loss = pg + 0.5 * ((v - b_ret[mb]) ** 2).mean() - 0.01 * ent.mean()
                opt.zero_grad()
                loss.backward()
                nn.utils.clip_grad_norm_(agent.parameters(), 0.5)
                opt.step()
    seconds = time.perf_counter() - t0
    recent = returns[-20:]
    print(
        f"{steps} steps in {seconds:.1f} s ({steps / seconds:.0f} steps/s); {len(returns)} episodes; "
        f"mean return of the last {len(recent)}: {np.mean(recent) if recent else float('nan'):.1f}"
    )
    envs.close()


if __name__ == "__main__":
    main()
