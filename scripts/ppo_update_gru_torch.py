"""PyTorch CPU baseline of exactly the recurrent update in learners/src/bench_support.rs.

The paper's RNN: separate actor and critic trunks, each 134 -> 512-256-256 ELU -> GRU 256 ->
256 ELU, a mean head (20 actions) + state-independent log-std, a value head; 64 sequences of 50
steps (3 200 rows), starting from stored hidden states and reset at episode starts (the same
rule as the Rust side, about one per 40 steps). PPO clipped surrogate (clip 0.1) + 0.0005 x
value loss, backward through time, global-norm clipping to 1.0, Adam (actor lr 3e-4, critic lr
1e-3).

Resets inside a sequence rule out one nn.GRU call over it, so the default mode steps nn.GRU one
step at a time with the hidden state masked (what PPO implementations with recurrent policies
do, e.g. CleanRL's ppo_atari_lstm). `--whole` instead runs nn.GRU over each whole sequence and
ignores the resets: PyTorch's fastest path (one input projection for all steps), a different
computation, reported as a lower bound on PyTorch's time.

Run with a plain `pip install torch`:
    python scripts/ppo_update_gru_torch.py [iterations] [--whole]
"""
import math
import sys
import time

import torch
import torch.nn as nn

STEPS, SEQUENCES, INPUT_DIM, ACTION_DIM, GRU = 50, 64, 134, 20, 256
ROWS = STEPS * SEQUENCES


def episode_start(t, b):
    # Same rule as bench_support::episode_start.
    return (t + 13 * b) % 40 == 0


def mlp(widths):
    layers = []
    for a, b in zip(widths[:-1], widths[1:]):
        layers += [nn.Linear(a, b), nn.ELU()]
    return nn.Sequential(*layers)


class Trunk(nn.Module):
    def __init__(self):
        super().__init__()
        self.pre = mlp([INPUT_DIM, 512, 256, 256])
        self.gru = nn.GRU(256, GRU)
        self.post = mlp([GRU, 256])

    def forward(self, x, keep, h0, whole):
        # x: [STEPS*SEQUENCES, INPUT_DIM] step-major; keep: [STEPS, SEQUENCES, 1]; h0: [SEQUENCES, GRU].
        f = self.pre(x).view(STEPS, SEQUENCES, -1)
        if whole:
            out, _ = self.gru(f, (h0 * keep[0]).unsqueeze(0))
        else:
            h = h0.unsqueeze(0)
            outs = []
            for t in range(STEPS):
                h = h * keep[t].unsqueeze(0)
                o, h = self.gru(f[t : t + 1], h)
                outs.append(o)
            out = torch.cat(outs, 0)
        return self.post(out.reshape(ROWS, GRU))


class ActorCritic(nn.Module):
    def __init__(self):
        super().__init__()
        self.actor = Trunk()
        self.mu = nn.Linear(256, ACTION_DIM)
        self.log_std = nn.Parameter(torch.zeros(1, ACTION_DIM))
        self.critic = Trunk()
        self.value = nn.Linear(256, 1)


def main():
    args = [a for a in sys.argv[1:] if not a.startswith("--")]
    whole = "--whole" in sys.argv[1:]
    iters = int(args[0]) if args else 20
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
    keep = torch.tensor(
        [[[0.0 if episode_start(t, b) else 1.0] for b in range(SEQUENCES)] for t in range(STEPS)]
    )
    h0_actor = (torch.rand(SEQUENCES, GRU) * 2 - 1) * 0.5
    h0_critic = (torch.rand(SEQUENCES, GRU) * 2 - 1) * 0.5

    def step():
        mean = net.mu(net.actor(x, keep, h0_actor, whole))
        log_std = net.log_std
        z = (actions - mean) * torch.exp(-log_std)
        logp = (-0.5 * z * z - log_std - 0.5 * math.log(2 * math.pi)).sum(1)
        log_ratio = logp - old_logp
        ratio = log_ratio.exp()
        surr = torch.min(ratio * adv, ratio.clamp(0.9, 1.1) * adv)
        policy_loss = -surr.mean()
        value = net.value(net.critic(x, keep, h0_critic, whole)).squeeze(1)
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
    mode = "whole sequences, no resets" if whole else "stepwise with resets"
    print(f"torch {torch.__version__} recurrent PPO update ({SEQUENCES} x {STEPS} steps, {mode}): "
          f"median {times[iters // 2]:.1f} ms, min {times[0]:.1f} ms over {iters} ({torch.get_num_threads()} threads)")


if __name__ == "__main__":
    main()
