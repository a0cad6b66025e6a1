"""``python -m inhand.train`` (console script ``inhand-train``): ``inhand train`` on a Ray
cluster; ``python -m inhand.distill`` (``inhand-distill``) the same for ``inhand distill``. The
cluster's options come first; every other option is the command's own (``--task``,
``--backend``, ``--preset``, ``--config``, ``--set``, ``--out``, ``--resume``, ``--teacher``, …).

    python -m inhand.train --ray-address auto --workers 4 --envs-per-worker 64 \\
        --task up@cube --backend mujoco --out runs/up-cube
"""

from __future__ import annotations

import argparse
import sys
from typing import Sequence


def main(argv: Sequence[str] | None = None, command: str = "train") -> int:
    parser = argparse.ArgumentParser(
        prog=f"python -m inhand.{command}",
        description=f"inhand {command} with its rollouts collected by Ray workers; every option "
        f"not listed here is inhand {command}'s own (see `inhand {command} --help`).",
    )
    parser.add_argument("--ray-address", default=None,
                        help="HOST:PORT of the cluster's head, `auto` for the one `ray start` "
                        "runs on this machine; default: a local Ray on this machine")
    parser.add_argument("--workers", type=int, default=1, help="rollout workers (Ray actors)")
    parser.add_argument("--envs-per-worker", type=int, default=None,
                        help="environments per worker (default: the run's num_envs / workers)")
    parser.add_argument("--cpus-per-worker", type=float, default=1.0,
                        help="CPUs Ray reserves for each worker")
    parser.add_argument("--max-restarts", type=int, default=3,
                        help="replacements of a failed worker before it is dropped")
    ours, rest = parser.parse_known_args(argv)
    envs = ours.envs_per_worker
    if envs is None:
        num_envs = _num_envs(rest)
        if num_envs is None or num_envs % ours.workers:
            parser.error("give --envs-per-worker (or --num-envs divisible by --workers)")
        envs = num_envs // ours.workers
        rest = _without_num_envs(rest)
    try:
        from . import cluster  # Ray is imported only when a run starts
    except ImportError as e:
        print(f"Error: {e}", file=sys.stderr)
        return 2

    run = cluster.train if command == "train" else cluster.distill
    try:
        run(rest, workers=ours.workers, envs_per_worker=envs, address=ours.ray_address,
            cpus_per_worker=ours.cpus_per_worker, max_restarts=ours.max_restarts)
    except (ValueError, ConnectionError, RuntimeError) as e:
        print(f"Error: {e}", file=sys.stderr)
        return 2
    return 0


def _num_envs(args: list[str]) -> int | None:
    for i, a in enumerate(args):
        if a == "--num-envs" and i + 1 < len(args):
            return int(args[i + 1])
        if a.startswith("--num-envs="):
            return int(a.split("=", 1)[1])
    return None


def _without_num_envs(args: list[str]) -> list[str]:
    out, skip = [], False
    for a in args:
        if skip:
            skip = False
        elif a == "--num-envs":
            skip = True
        elif not a.startswith("--num-envs="):
            out.append(a)
    return out


if __name__ == "__main__":
    sys.exit(main())
