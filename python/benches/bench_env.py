"""Python-side env steps/s, measured like `inhand bench-env` measures the Rust side: the paper
preset, `TASK@cube`, the same sinusoidal actions, 20 warm-up steps after a seeded reset, the best
of 3 rounds of `--steps` timed steps — but every step goes through
`InhandVectorEnv.step` (numpy in and out, Gymnasium infos).

    python python/benches/bench_env.py --task up --backend rapier --envs 8 --threads 2
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import inhand


def wave_actions(step: int, num_envs: int) -> np.ndarray:
    """`inhand_tasks::throughput::wave_actions` in numpy (float32, same formula)."""
    a = np.arange(20, dtype=np.float32)[None, :]
    e = np.arange(num_envs, dtype=np.float32)[:, None]
    phase = np.float32(0.37) * a + np.float32(0.11) * e
    return (np.sin(np.float32(0.05) * np.float32(step) + phase) * np.float32(0.5)).astype(np.float32)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--task", default="up")
    p.add_argument("--backend", default="rapier")
    p.add_argument("--envs", type=int, default=8)
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--steps", type=int, default=200)
    p.add_argument("--warmup", type=int, default=20)
    args = p.parse_args()
    envs = inhand.make_vec(f"{args.task}@cube", backend=args.backend, num_envs=args.envs,
                           num_threads=args.threads, preset="paper")
    best = float("inf")
    for round_ in range(3):
        envs.reset(seed=round_)
        for s in range(args.warmup):
            envs.step(wave_actions(s, args.envs))
        t0 = time.perf_counter()
        for s in range(args.steps):
            envs.step(wave_actions(args.warmup + s, args.envs))
        best = min(best, time.perf_counter() - t0)
    rate = args.envs * args.steps / best
    print(f"python {args.backend:<8} {args.task:<11} {args.envs:>4} {args.threads:>7} {rate:>12.0f}")


if __name__ == "__main__":
    main()
