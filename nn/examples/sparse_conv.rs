//! Sparse convolution benchmark: one 3×3×3 submanifold layer, 32→32 channels, on 20 k voxels
//! of a random spherical shell (radius 0.1 m, 3 mm voxels), forward and forward + backward, on 1
//! and 2 threads; effective GFLOP/s (2·pairs·C_in·C_out per pass) against the dense GEMM rate of
//! the same product size measured in the same process:
//! `cargo run --release -p inhand-nn --example sparse_conv`.
//!
//! Two more modes serve `scripts/spconv_parity.sh`, which puts the layer beside spconv's:
//! * `--export DIR` writes the shell's voxels and one forward pass of the layer as raw
//!   little-endian files: `coords.i32` (`N × 3`), `x.f32` (`N × 32`), `w.f32` (`27 × 32 × 32`,
//!   offset `k = 9·(dx+1) + 3·(dy+1) + (dz+1)`, then `[C_in × C_out]`, the input voxel being
//!   the output voxel + δ) and `y.f32` (`N × 32`);
//! * `--time DIR THREADS [RUNS]` reads `DIR/coords.i32` and prints one line with the best of
//!   `RUNS` (default 10) times for building the map, the forward kernel, the forward op and
//!   forward + backward, on `THREADS` threads.

use std::path::Path;
use std::time::Instant;

use candle_core::{Device, Tensor, Var};
use inhand_nn::kernels::matmul::{matmul, MatRef};
use inhand_nn::sparse::conv::{forward_kernel, input_grad_kernel, weight_grad_kernel};
use inhand_nn::sparse::{sparse_conv, Coords, KernelMap};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

#[path = "../benches/support/shell.rs"]
mod shell;
use shell::{shell, VOXELS};

const C: usize = 32;
const RUNS: usize = 10;

fn best_of(mut f: impl FnMut()) -> f64 {
    f();
    (0..RUNS)
        .map(|_| {
            let t = Instant::now();
            f();
            t.elapsed().as_secs_f64()
        })
        .fold(f64::MAX, f64::min)
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let outcome = match args.as_slice() {
        [] => {
            report();
            Ok(())
        }
        ["--export", dir] => export(Path::new(dir)),
        ["--time", dir, threads] => time(Path::new(dir), threads, "10"),
        ["--time", dir, threads, runs] => time(Path::new(dir), threads, runs),
        _ => Err("usage: sparse_conv [--export DIR | --time DIR THREADS [RUNS]]".into()),
    };
    if let Err(e) = outcome {
        eprintln!("sparse_conv: {e}");
        std::process::exit(2);
    }
}

fn random_values(n: usize, rng: &mut ChaCha8Rng) -> Vec<f32> {
    (0..n).map(|_| rng.gen_range(-1.0f32..1.0)).collect()
}

fn write_raw<T: Copy>(
    path: &Path,
    values: &[T],
    to_le: impl Fn(T) -> [u8; 4],
) -> Result<(), String> {
    let bytes: Vec<u8> = values.iter().flat_map(|&v| to_le(v)).collect();
    std::fs::write(path, bytes).map_err(|e| format!("writing {}: {e}", path.display()))
}

/// The shell's voxels, features, weights and the forward kernel's output, for another engine
/// to read back.
fn export(dir: &Path) -> Result<(), String> {
    std::fs::create_dir_all(dir).map_err(|e| format!("creating {}: {e}", dir.display()))?;
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let coords = shell(&mut rng);
    let map = KernelMap::submanifold(&coords, 3).map_err(|e| e.to_string())?;
    let (x, w) = (
        random_values(VOXELS * C, &mut rng),
        random_values(27 * C * C, &mut rng),
    );
    let mut y = vec![0.0f32; VOXELS * C];
    forward_kernel(&map, &x, &w, &mut y, (C, C)).map_err(|e| e.to_string())?;
    let xyz: Vec<i32> = coords
        .coords()
        .iter()
        .flat_map(|c| [c[1], c[2], c[3]])
        .collect();
    write_raw(&dir.join("coords.i32"), &xyz, i32::to_le_bytes)?;
    write_raw(&dir.join("x.f32"), &x, f32::to_le_bytes)?;
    write_raw(&dir.join("w.f32"), &w, f32::to_le_bytes)?;
    write_raw(&dir.join("y.f32"), &y, f32::to_le_bytes)?;
    println!(
        "exported {} voxels, {} pairs to {}",
        coords.len(),
        map.n_pairs(),
        dir.display()
    );
    Ok(())
}

/// Best-of-`runs` times of the layer on the voxels of `dir/coords.i32`, on `threads` threads.
fn time(dir: &Path, threads: &str, runs: &str) -> Result<(), String> {
    let positive = |v: &str, what: &str| {
        v.parse::<usize>()
            .ok()
            .filter(|&n| n > 0)
            .ok_or(format!("{what} must be a positive integer, got {v:?}"))
    };
    let (threads, runs) = (positive(threads, "THREADS")?, positive(runs, "RUNS")?);
    let path = dir.join("coords.i32");
    let bytes = std::fs::read(&path).map_err(|e| format!("reading {}: {e}", path.display()))?;
    if bytes.len() % 12 != 0 {
        return Err(format!(
            "{}: not a whole number of (x, y, z) i32 triples",
            path.display()
        ));
    }
    let coords: Vec<[i32; 4]> = bytes
        .chunks_exact(12)
        .map(|t| {
            let v = |i: usize| i32::from_le_bytes([t[i], t[i + 1], t[i + 2], t[i + 3]]);
            [0, v(0), v(4), v(8)]
        })
        .collect();
    let coords = Coords::new(coords).map_err(|e| e.to_string())?;
    let n = coords.len();
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let (x, w) = (
        random_values(n * C, &mut rng),
        random_values(27 * C * C, &mut rng),
    );
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| e.to_string())?;
    pool.install(|| -> Result<(), String> {
        let map = KernelMap::submanifold(&coords, 3)
            .map_err(|e| e.to_string())?
            .into_shared();
        let best = |f: &mut dyn FnMut()| {
            f();
            (0..runs)
                .map(|_| {
                    let t = Instant::now();
                    f();
                    t.elapsed().as_secs_f64() * 1e3
                })
                .fold(f64::MAX, f64::min)
        };
        let maps_ms = best(&mut || {
            KernelMap::submanifold(&coords, 3).expect("map");
        });
        let mut y = vec![0.0f32; n * C];
        let kernel_ms = best(&mut || forward_kernel(&map, &x, &w, &mut y, (C, C)).expect("fwd"));
        let dev = Device::Cpu;
        let xv = Var::from_vec(x.clone(), (n, C), &dev).map_err(|e| e.to_string())?;
        let wv = Var::from_vec(w.clone(), (27, C, C), &dev).map_err(|e| e.to_string())?;
        let op_ms = best(&mut || {
            sparse_conv(xv.as_tensor(), wv.as_tensor(), &map).expect("conv");
        });
        let both_ms = best(&mut || {
            let y: Tensor = sparse_conv(xv.as_tensor(), wv.as_tensor(), &map).expect("conv");
            y.backward().expect("backward");
        });
        println!(
            "ours threads={threads} voxels={n} pairs={} maps_ms={maps_ms:.3} \
             forward_kernel_ms={kernel_ms:.3} forward_ms={op_ms:.3} forward_backward_ms={both_ms:.3}",
            map.n_pairs()
        );
        Ok(())
    })
}

/// The report of the module doc: kernels and candle ops against the dense GEMM rate.
fn report() {
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let coords = shell(&mut rng);
    let t = Instant::now();
    let map = KernelMap::submanifold(&coords, 3)
        .expect("map")
        .into_shared();
    let build_ms = t.elapsed().as_secs_f64() * 1e3;
    let pairs = map.n_pairs();
    let flops = 2.0 * (pairs * C * C) as f64;
    println!(
        "{} voxels, {} pairs ({:.1} neighbours/voxel), kernel map built in {:.1} ms; \
         one pass = {:.3} GFLOP",
        coords.len(),
        pairs,
        pairs as f64 / coords.len() as f64,
        build_ms,
        flops / 1e9
    );
    let (x, w, dy) = (
        random_values(VOXELS * C, &mut rng),
        random_values(27 * C * C, &mut rng),
        random_values(VOXELS * C, &mut rng),
    );
    let (a, b) = (
        random_values(pairs * C, &mut rng),
        random_values(C * C, &mut rng),
    );
    let dev = Device::Cpu;
    let xv = Var::from_vec(x.clone(), (VOXELS, C), &dev).expect("x");
    let wv = Var::from_vec(w.clone(), (27, C, C), &dev).expect("w");
    for threads in [1, 2] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .expect("pool");
        pool.install(|| {
            let mut out = vec![0.0f32; pairs * C];
            let gemm = best_of(|| {
                matmul(
                    &mut out,
                    MatRef::new(&a, pairs, C),
                    MatRef::new(&b, C, C),
                    false,
                )
            });
            let (mut y, mut dx, mut dw) = (
                vec![0.0f32; VOXELS * C],
                vec![0.0f32; VOXELS * C],
                vec![0.0f32; 27 * C * C],
            );
            let fwd = best_of(|| forward_kernel(&map, &x, &w, &mut y, (C, C)).expect("fwd"));
            let bx = best_of(|| input_grad_kernel(&map, &dy, &w, &mut dx, (C, C)).expect("dx"));
            let bw = best_of(|| weight_grad_kernel(&map, &x, &dy, &mut dw, (C, C)).expect("dw"));
            let candle_fwd = best_of(|| {
                sparse_conv(xv.as_tensor(), wv.as_tensor(), &map).expect("conv");
            });
            let candle_both = best_of(|| {
                let y: Tensor = sparse_conv(xv.as_tensor(), wv.as_tensor(), &map).expect("conv");
                y.backward().expect("backward");
            });
            let rate = |s: f64, passes: f64| passes * flops / s / 1e9;
            let g = rate(gemm, 1.0);
            println!("--- {threads} thread(s) ---");
            println!(
                "dense GEMM [{pairs}×{C}]·[{C}×{C}]: {:6.2} ms {:6.1} GFLOP/s",
                gemm * 1e3,
                g
            );
            for (name, s, passes) in [
                ("forward kernel", fwd, 1.0),
                ("input-grad kernel", bx, 1.0),
                ("weight-grad kernel", bw, 1.0),
                ("candle forward", candle_fwd, 1.0),
                ("candle forward+backward", candle_both, 3.0),
            ] {
                println!(
                    "{name:<24} {:6.2} ms {:6.1} GFLOP/s ({:3.0} % of GEMM)",
                    s * 1e3,
                    rate(s, passes),
                    100.0 * rate(s, passes) / g
                );
            }
        });
    }
    println!("spconv beside this layer, same voxels, alternating rounds: scripts/spconv_parity.sh");
}
