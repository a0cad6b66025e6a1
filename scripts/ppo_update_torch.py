"""PyTorch CPU baseline of exactly the update in learners/src/bench_support.rs.

4096 rows x 134 inputs, separate 512-256-256 ELU actor (mean head + state-independent log-std,
20 actions) and critic, PPO clipped surrogate (clip 0.1) + 0.0005 x value loss, backward,
global-norm clipping to 1.0, Adam (actor lr 3e-4, critic lr 1e-3). Run with a plain
`pip install torch`:  python scripts/ppo_update_torch.py [iterations]
"""
import math
import sys
import time

import torch
import torch.nn as nn

ROWS, INPUT_DIM, ACTION_DIM = 4096, 134, 20


def mlp(widths):
    layers = []
    for a, b in zip(widths[:-1], widths[1:]):
        layers += [nn.Linear(a, b), nn.ELU()]
    return nn.Sequential(*layers)


class ActorCritic(nn.Module):
    def __init__(self):
        super().__init__()
        self.actor = mlp([INPUT_DIM, 512, 256, 256])
        self.mu = nn.Linear(256, ACTION_DIM)
        self.log_std = nn.Parameter(torch.zeros(1, ACTION_DIM))
        self.critic = mlp([INPUT_DIM, 512, 256, 256])
        self.value = nn.Linear(256, 1)


def main():
    iters = int(sys.argv[1]) if len(sys.argv) > 1 else 20
    torch.manual_seed(0)
    net = ActorCritic()
    actor_params = list(net.actor.parameters()) + list(net.mu.parameters()) + [net.log_std]
    critic_params = list(net.critic.parameters()) + list(net.value.parameters())
    opt = torch.optim.Adam([{"params": actor_params, "lr": 3e-4}, {"params": critic_params, "lr": 1e-3}], eps=1e-8)
    x = torch.rand(ROWS, INPUT_DIM) * 2 - 1
    actions = torch.rand(ROWS, ACTION_DIM) * 2 - 1
    old_logp = torch.rand(ROWS) * 2 - 1 - 18.0
    adv = torch.rand(ROWS) * 2 - 1
    returns = torch.rand(ROWS) * 2 - 1

    def step():
        mean = net.mu(net.actor(x))
        log_std = net.log_std
        z = (actions - mean) * torch.exp(-log_std)
        logp = (-0.5 * z * z - log_std - 0.5 * math.log(2 * math.pi)).sum(1)
        log_ratio = logp - old_logp
        ratio = log_ratio.exp()
        surr = torch.min(ratio * adv, ratio.clamp(0.9, 1.1) * adv)
        policy_loss = -surr.mean()
        value = net.value(net.critic(x)).squeeze(1)
        value_loss = 0.5 * ((value - returns) ** 2).mean()
        entropy = (log_std + 0.5 + 0.5 * math.log(2 * math.pi)).sum(1).mean()
        loss = policy_loss + 0.0005 * value_loss - 0.0 * entropy
        opt.zero_grad(set_to_none=True)
        loss.backward()
        torch.nn.utils.clip_grad_norm_(actor_params + critic_params, 1.0)
        opt.step()
        with torch.no_grad():
            _ = ((ratio - 1) - log_ratio).mean().item(), ((ratio - 1).abs() > 0.1).float().mean().item()

    for _ in range(3):
        step()
    times = []
    for _ in range(iters):
        t = time.perf_counter()
        step()
        times.append((time.perf_counter() - t) * 1e3)
    times.sort()
    print(f"torch {torch.__version__} PPO update: median {times[iters // 2]:.1f} ms, min {times[0]:.1f} ms "
          f"over {iters} ({torch.get_num_threads()} threads)")


if __name__ == "__main__":
    main()
