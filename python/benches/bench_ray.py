"""Rollout throughput through Ray against the same env stepped in-process.

    target/pyenv/bin/python python/benches/bench_ray.py [--backend mujoco] [--envs 16] [--steps 128]

Each configuration collects the same total number of env steps with the policy's mean actions
(``policies/up-cube``): in-process (one vector env, ``num_threads`` = 2 and = 1), then 1 and 2
Ray workers holding ``envs / workers`` envs each on one env thread. The ratio to the in-process
2-thread figure is the distribution layer's cost (serialization of the numpy batches, actor
calls). Rounds alternate so that machine drift hits every configuration alike; medians printed.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
import ray

import inhand
import inhand.ray as ir

POLICY = "policies/up-cube"


def in_process(args, threads: int) -> float:
    envs = inhand.make_vec(args.task, backend=args.backend, num_envs=args.envs, seed=0,
                           num_threads=threads)
    policy = inhand.Policy.load(POLICY)
    obs, _ = envs.reset()
    start = np.ones(args.envs, dtype=bool)
    rng = np.random.default_rng(0)
    ir.rollout(envs, policy, 8, rng, obs, start)  # warm-up
    t0 = time.perf_counter()
    ir.rollout(envs, policy, args.steps, rng, obs, start)
    return args.envs * args.steps / (time.perf_counter() - t0)


def through_ray(args, workers) -> float:
    ir.collect(workers, 8)  # warm-up
    t0 = time.perf_counter()
    ir.collect(workers, args.steps)
    return args.envs * args.steps / (time.perf_counter() - t0)


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--task", default="up@cube")
    p.add_argument("--backend", default="mujoco")
    p.add_argument("--envs", type=int, default=16)
    p.add_argument("--steps", type=int, default=128)
    p.add_argument("--rounds", type=int, default=3)
    args = p.parse_args()
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    pools = {
        k: ir.make_workers(k, policy=POLICY, task=args.task, backend=args.backend,
                           num_envs=args.envs // k, seed=0, num_cpus=0.5)
        for k in (1, 2)
    }
    rates: dict[str, list[float]] = {}
    for _ in range(args.rounds):
        rates.setdefault("in-process, 2 threads", []).append(in_process(args, 2))
        rates.setdefault("in-process, 1 thread", []).append(in_process(args, 1))
        for k, workers in pools.items():
            rates.setdefault(f"Ray, {k} worker(s)", []).append(through_ray(args, workers))
    base = statistics.median(rates["in-process, 2 threads"])
    print(f"{args.task} on {args.backend}, {args.envs} envs, {args.steps} steps per collection, "
          f"median of {args.rounds} rounds")
    for name, r in rates.items():
        m = statistics.median(r)
        print(f"  {name:<24} {m:9.0f} env steps/s  ({m / base:.2f}x in-process 2 threads)")
    ray.shutdown()


if __name__ == "__main__":
    main()
