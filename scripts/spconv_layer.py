"""spconv's side of scripts/spconv_parity.sh: the same 3×3×3 submanifold layer, 32 → 32 channels,
on the voxels that `sparse_conv --export DIR` wrote.

    python scripts/spconv_layer.py check DIR          # same output as ours, or exit 1
    python scripts/spconv_layer.py time DIR THREADS [RUNS]

`check` loads our features and weights into spconv's SubMConv3d and compares its output with
ours (y.f32) on one thread, where it must agree; it finds which of spconv's kernel index
conventions is ours (input voxel = output voxel + δ, or − δ). It then counts, over three runs on
two threads, the output rows where spconv differs from ours (its CPU pairs have been seen to
change from run to run there). `time` prints one line with the best of RUNS (default 10) times:
the layer with its index pairs built in the call (a fresh tensor), and with the pairs cached
(spconv keeps them on the tensor under the layer's indice_key), under torch.no_grad().
"""

import pathlib
import sys
import time

import numpy as np
import spconv as spconv_package
import spconv.pytorch as spconv
import torch

C = 32


def load(directory):
    d = pathlib.Path(directory)
    xyz = np.fromfile(d / "coords.i32", dtype="<i4").reshape(-1, 3)
    return d, xyz


def sparse_tensor(xyz, features):
    low = xyz.min(axis=0)
    shifted = xyz - low
    indices = np.concatenate([np.zeros((len(xyz), 1), dtype=np.int32), shifted], axis=1)
    shape = (shifted.max(axis=0) + 1).tolist()
    return spconv.SparseConvTensor(
        torch.from_numpy(features), torch.from_numpy(indices.astype(np.int32)), shape, 1
    )


def layer():
    return spconv.SubMConv3d(C, C, 3, bias=False, indice_key="subm").eval()


def spconv_weight(ours, param_shape, sign):
    """Our [27, C_in, C_out] weight (offset k = 9·(dx+1) + 3·(dy+1) + (dz+1)) in spconv's layout
    for kernel index (a, b, c) ↔ δ = sign·(a−1, b−1, c−1)."""
    w = ours.reshape(3, 3, 3, C, C)  # [dx, dy, dz, in, out]
    if sign < 0:
        w = w[::-1, ::-1, ::-1]
    if tuple(param_shape) == (C, 3, 3, 3, C):  # KRSC: [out, a, b, c, in]
        w = np.transpose(w, (4, 0, 1, 2, 3))
    elif tuple(param_shape) == (3, 3, 3, C, C):  # RSCK: [a, b, c, in, out]
        pass
    else:
        raise SystemExit(f"spconv_layer: unknown SubMConv3d weight shape {tuple(param_shape)}")
    return torch.from_numpy(np.ascontiguousarray(w))


def check(directory):
    d, xyz = load(directory)
    x = np.fromfile(d / "x.f32", dtype="<f4").reshape(-1, C)
    w = np.fromfile(d / "w.f32", dtype="<f4")
    y_ours = np.fromfile(d / "y.f32", dtype="<f4").reshape(-1, C)
    conv = layer()
    tolerance = 1e-4 * float(np.abs(y_ours).max())

    def run(threads):
        torch.set_num_threads(threads)
        with torch.no_grad():
            out = conv(sparse_tensor(xyz, x)).features.numpy()
        # Output rows are the input voxels, in input order (submanifold).
        return np.abs(out - y_ours).max(axis=1)

    errors = {}
    for sign in (1, -1):
        with torch.no_grad():
            conv.weight.copy_(spconv_weight(w, conv.weight.shape, sign))
        errors[sign] = run(1)
    sign = min(errors, key=lambda s: errors[s].max())
    with torch.no_grad():
        conv.weight.copy_(spconv_weight(w, conv.weight.shape, sign))
    worst = float(errors[sign].max())
    ok = worst <= tolerance
    print(
        f"spconv {spconv_package.__version__} check, 1 thread: {len(xyz)} voxels, "
        f"max |Δy| = {worst:.2e} with δ sign {sign:+d}: {'same output' if ok else 'DIFFERENT OUTPUT'}"
    )
    # On more threads spconv's CPU index pairs have been seen to differ from run to run: count
    # the output rows that differ from ours, three runs.
    wrong = [int((run(2) > tolerance).sum()) for _ in range(3)]
    print(f"spconv check, 2 threads, 3 runs: output rows unlike ours (of {len(xyz)}): {wrong}")
    if not ok:
        sys.exit(1)


def best_ms(runs, f):
    f()
    best = float("inf")
    for _ in range(runs):
        t = time.perf_counter()
        f()
        best = min(best, time.perf_counter() - t)
    return best * 1e3


def time_layer(directory, threads, runs):
    torch.set_num_threads(threads)
    _, xyz = load(directory)
    rng = np.random.default_rng(1)
    x = rng.uniform(-1, 1, size=(len(xyz), C)).astype(np.float32)
    conv = layer()
    with torch.no_grad():
        fresh_ms = best_ms(runs, lambda: conv(sparse_tensor(xyz, x)))
        # The output carries the layer's index pairs under its indice_key; a tensor with the
        # same indices and new features reuses them.
        cached = conv(sparse_tensor(xyz, x)).replace_feature(torch.from_numpy(x))
        cached_ms = best_ms(runs, lambda: conv(cached))
    print(
        f"spconv threads={threads} voxels={len(xyz)} maps_forward_ms={fresh_ms:.3f} "
        f"forward_ms={cached_ms:.3f}"
    )


def main(argv):
    if len(argv) == 2 and argv[0] == "check":
        check(argv[1])
    elif len(argv) in (3, 4) and argv[0] == "time":
        time_layer(argv[1], int(argv[2]), int(argv[3]) if len(argv) == 4 else 10)
    else:
        raise SystemExit(__doc__)


if __name__ == "__main__":
    main(sys.argv[1:])
