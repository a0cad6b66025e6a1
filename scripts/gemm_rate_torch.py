"""PyTorch CPU counterpart of nn/examples/gemm_rate.rs: the same products, best of 15.

python scripts/gemm_rate_torch.py   (needs a plain `pip install torch`)
"""
import time

import torch

ROWS, WIDTHS = 4096, [134, 512, 256, 256, 20]


def best_of(runs, f):
    f()
    best = float("inf")
    for _ in range(runs):
        t = time.perf_counter()
        f()
        best = min(best, time.perf_counter() - t)
    return best


def main():
    total_flops = total_s = 0.0
    for k, n in zip(WIDTHS[:-1], WIDTHS[1:]):
        x, w, dy = torch.rand(ROWS, k), torch.rand(k, n), torch.rand(ROWS, n)
        cases = [("x·W", lambda: x @ w), ("xᵀ·dy", lambda: x.t() @ dy)]
        if k != WIDTHS[0]:
            cases.append(("dy·Wᵀ", lambda: dy @ w.t()))
        for name, f in cases:
            s = best_of(15, f)
            flops = 2.0 * ROWS * k * n
            total_flops += flops
            total_s += s
            print(f"{k:>4}->{n:<4} {name:<10} {s * 1e3:6.2f} ms {flops / s / 1e9:6.1f} GFLOP/s")
    print(f"one trunk, forward + backward: {total_flops / 1e9:.2f} GFLOP in {total_s * 1e3:.1f} ms = "
          f"{total_flops / total_s / 1e9:.1f} GFLOP/s ({torch.get_num_threads()} threads)")


if __name__ == "__main__":
    main()
