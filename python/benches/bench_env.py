"""Python-side env steps/s against the Rust side, in one process: the Rust side measured
exactly as `inhand bench-env` measures it (`inhand._native.bench_rust_env`: the paper preset,
`TASK@cube`, sinusoidal actions, 20 warm-up steps after a seeded reset, best of 3 blocks of
`--steps` timed steps), the Python side the same way but with every step going through
`InhandVectorEnv.step` (numpy in and out, Gymnasium infos). Rounds alternate between the two
sides so a busy machine slows both alike; the ratio is printed per round and as a median.

    python python/benches/bench_env.py --task up --backend mujoco --envs 8 --threads 1 --rounds 5
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

import inhand
from inhand import _native


def wave_actions(step: int, num_envs: int) -> np.ndarray:
    """`inhand_tasks::throughput::wave_actions` in numpy (float32, same formula)."""
    a = np.arange(20, dtype=np.float32)[None, :]
    e = np.arange(num_envs, dtype=np.float32)[:, None]
    phase = np.float32(0.37) * a + np.float32(0.11) * e
    return (np.sin(np.float32(0.05) * np.float32(step) + phase) * np.float32(0.5)).astype(np.float32)


def python_rate(envs, num_envs: int, steps: int, warmup: int) -> float:
    """Best of 3 blocks, as the Rust side does."""
    best = float("inf")
    for round_ in range(3):
        envs.reset(seed=round_)
        for s in range(warmup):
            envs.step(wave_actions(s, num_envs))
        t0 = time.perf_counter()
        for s in range(steps):
            envs.step(wave_actions(warmup + s, num_envs))
        best = min(best, time.perf_counter() - t0)
    return num_envs * steps / best


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--task", default="up")
    p.add_argument("--backend", default="rapier")
    p.add_argument("--envs", type=int, default=8)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--steps", type=int, default=200)
    p.add_argument("--warmup", type=int, default=20)
    p.add_argument("--rounds", type=int, default=3)
    args = p.parse_args()
    envs = inhand.make_vec(f"{args.task}@cube", backend=args.backend, num_envs=args.envs,
                           num_threads=args.threads, preset="paper")
    print(f"{args.task}@cube, {args.backend}, {args.envs} envs, {args.threads} thread(s)")
    print("round  rust env_steps/s  python env_steps/s  python/rust")
    ratios = []
    for r in range(args.rounds):
        rust = _native.bench_rust_env(task=args.task, backend=args.backend, num_envs=args.envs,
                                      num_threads=args.threads, steps=args.steps,
                                      warmup=args.warmup)
        python = python_rate(envs, args.envs, args.steps, args.warmup)
        ratios.append(python / rust)
        print(f"{r:>5}  {rust:>16.0f}  {python:>18.0f}  {python / rust:>11.3f}")
    print(f"median python/rust {statistics.median(ratios):.3f} "
          f"(range {min(ratios):.3f}–{max(ratios):.3f})")


if __name__ == "__main__":
    main()
