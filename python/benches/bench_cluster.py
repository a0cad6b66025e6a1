"""Training throughput of the Ray trainer against `inhand train` on the same cores.

    target/pyenv/bin/python python/benches/bench_cluster.py [--task up@cube] [--backend mujoco] \\
        [--envs 16] [--updates 6] [--rounds 2] [--workers 1 2]

Every configuration trains the same recipe (the default preset, `--set update.rollout_steps=…`) on
`--envs` environments in all for `--updates` updates from scratch: `inhand train` in one process
(every core), then `python -m inhand.train` on a local Ray of this machine's cores with each
`--workers` count (`envs / workers` environments and `cores / workers` CPUs each). Throughput is
env steps/s of the training loop (rollouts, transfers, updates) between the end of the first
update and the end of the last, from each run's metrics.csv, so start-up (Ray, scene builds) is
not counted. Rounds alternate the configurations so that drift hits each alike; medians
printed, with each configuration's ratio to `inhand train`.
"""

from __future__ import annotations

import argparse
import csv
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
INHAND = REPO / "target" / "release" / "inhand"


def loop_rate(run: Path) -> float:
    with open(run / "metrics.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    first, last = rows[0], rows[-1]
    steps = int(last["env_steps"]) - int(first["env_steps"])
    return steps / (float(last["wall_s"]) - float(first["wall_s"]))


def train_args(args, out: Path) -> list[str]:
    return ["--task", args.task, "--backend", args.backend, "--out", str(out), "--quiet",
            "--final-eval-episodes", "0", "--seed", "0",
            "--total-steps", str(args.envs * args.rollout * args.updates),
            "--set", f"update.rollout_steps={args.rollout}", "--set", "checkpoint_every=0"]


def local(args, out: Path) -> float:
    subprocess.run([str(INHAND), "train", *train_args(args, out), "--num-envs", str(args.envs)],
                   check=True, capture_output=True)
    return loop_rate(out)


def cluster(args, out: Path, workers: int) -> float:
    cores = os.cpu_count() or 1
    subprocess.run([sys.executable, "-m", "inhand.train", "--workers", str(workers),
                    "--envs-per-worker", str(args.envs // workers),
                    "--cpus-per-worker", str(max(1, cores // workers)), *train_args(args, out)],
                   check=True, capture_output=True)
    return loop_rate(out)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--task", default="up@cube")
    p.add_argument("--backend", default="mujoco")
    p.add_argument("--envs", type=int, default=16)
    p.add_argument("--rollout", type=int, default=32)
    p.add_argument("--updates", type=int, default=6)
    p.add_argument("--rounds", type=int, default=2)
    p.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    args = p.parse_args()
    rates: dict[str, list[float]] = {"inhand train": []}
    for w in args.workers:
        rates[f"{w} Ray worker{'s' if w > 1 else ''}"] = []
    with tempfile.TemporaryDirectory() as tmp:
        for r in range(args.rounds):
            rates["inhand train"].append(local(args, Path(tmp) / f"local{r}"))
            for w in args.workers:
                key = f"{w} Ray worker{'s' if w > 1 else ''}"
                rates[key].append(cluster(args, Path(tmp) / f"w{w}-{r}", w))
    base = statistics.median(rates["inhand train"])
    print(f"{args.task} on {args.backend}, {args.envs} envs in all, rollout {args.rollout}, "
          f"{args.updates} updates, {os.cpu_count()} cores, median of {args.rounds}")
    print("| configuration | env steps/s | ratio to inhand train |")
    print("|---|---|---|")
    for key, values in rates.items():
        m = statistics.median(values)
        print(f"| {key} | {m:,.0f} | {m / base:.2f} |")


if __name__ == "__main__":
    main()
