//! Sparse3D-IMPALA-Net throughput: samples/s for building the kernel maps, forward, and
//! forward + backward, on random spherical-shell clouds of a given voxel count (3 mm voxels,
//! the paper's resolution), one step of the GRU per sample.
//!
//! `cargo run --release -p inhand-nn --example sparse_impala_time -- [--voxels 6000]
//! [--batch 8] [--runs 5] [--paper] [--strided | --conv-max-pool]` (defaults: 6 000 voxels per
//! sample, batch 8, 5 timed runs, the default config; `--paper` for the paper-size widths, the
//! last two pick the downsampling). Reports the best run of each.

use std::time::Instant;

use candle_core::{Device, Tensor};
use candle_nn::VarMap;
use inhand_nn::nets::sparse_impala::{Downsample, SparseImpalaConfig, SparseImpalaNet};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const VOXEL_M: f32 = 0.003;

struct Args {
    voxels: usize,
    batch: usize,
    runs: usize,
    paper: bool,
    downsample: Option<Downsample>,
}

fn parse_args() -> Result<Args, String> {
    let mut args = Args {
        voxels: 6000,
        batch: 8,
        runs: 5,
        paper: false,
        downsample: None,
    };
    let mut it = std::env::args().skip(1);
    while let Some(a) = it.next() {
        let mut value = |name: &str| -> Result<usize, String> {
            it.next()
                .and_then(|v| v.parse().ok())
                .filter(|&v| v > 0)
                .ok_or(format!("{name} takes a positive integer"))
        };
        match a.as_str() {
            "--voxels" => args.voxels = value("--voxels")?,
            "--batch" => args.batch = value("--batch")?,
            "--runs" => args.runs = value("--runs")?,
            "--paper" => args.paper = true,
            "--strided" => args.downsample = Some(Downsample::StridedConv),
            "--conv-max-pool" => args.downsample = Some(Downsample::ConvMaxPool),
            other => return Err(format!("unknown argument {other}")),
        }
    }
    Ok(args)
}

/// Voxel coordinates of a 6 mm thick spherical shell with exactly `voxels` voxels (radius grown
/// with the count), and 5 features per voxel (random colour, occupancy 1, goal flag 0).
fn shell(rng: &mut ChaCha8Rng, voxels: usize) -> (Vec<[i32; 3]>, Vec<f32>) {
    // A shell two voxels thick has ≈ 2·4πr² voxels (r in voxels).
    let radius = ((voxels as f32 / (8.0 * std::f32::consts::PI)).sqrt() + 1.0) * VOXEL_M;
    let mut seen = std::collections::HashSet::new();
    let mut coords = Vec::with_capacity(voxels);
    while coords.len() < voxels {
        let d: [f32; 3] = std::array::from_fn(|_| rng.gen_range(-1.0f32..1.0));
        let n = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
        if !(0.1..=1.0).contains(&n) {
            continue;
        }
        let r = radius + rng.gen_range(-VOXEL_M..VOXEL_M);
        let v = d.map(|q| (q / n * r / VOXEL_M).floor() as i32);
        if seen.insert(v) {
            coords.push(v);
        }
    }
    let mut features = Vec::with_capacity(voxels * 5);
    for _ in 0..voxels {
        features.extend_from_slice(&[rng.gen(), rng.gen(), rng.gen(), 1.0, 0.0]);
    }
    (coords, features)
}

fn best_of(runs: usize, mut f: impl FnMut()) -> f64 {
    f();
    (0..runs)
        .map(|_| {
            let t = Instant::now();
            f();
            t.elapsed().as_secs_f64()
        })
        .fold(f64::MAX, f64::min)
}

fn main() {
    let args = match parse_args() {
        Ok(a) => a,
        Err(e) => {
            eprintln!("sparse_impala_time: {e}");
            std::process::exit(2);
        }
    };
    let mut cfg = if args.paper {
        SparseImpalaConfig::paper()
    } else {
        SparseImpalaConfig::default()
    };
    if let Some(d) = args.downsample {
        cfg.downsample = d;
    }
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let (mut coords, mut features) = (Vec::new(), Vec::new());
    for b in 0..args.batch {
        let (c, f) = shell(&mut rng, args.voxels);
        coords.extend(c.iter().map(|v| [b as i32, v[0], v[1], v[2]]));
        features.extend(f);
    }
    let vm = VarMap::new();
    let net = SparseImpalaNet::new(cfg.clone(), &vm, 0, -1.0).expect("network");
    let vector: Vec<f32> = (0..args.batch * cfg.vector_dim)
        .map(|_| rng.gen_range(-1.0..1.0))
        .collect();
    let vector = Tensor::from_vec(vector, (args.batch, cfg.vector_dim), &Device::Cpu).unwrap();
    let build = || {
        net.input(coords.clone(), features.clone(), args.batch)
            .expect("input")
    };
    let input = build();
    println!(
        "stages {:?} ({:?}), {} parameters, {} threads; batch {} × {} voxels; voxels per level {:?}",
        cfg.stage_channels,
        cfg.downsample,
        cfg.parameter_count(),
        rayon::current_num_threads(),
        args.batch,
        args.voxels,
        input.voxels_per_level()
    );
    let t_maps = best_of(args.runs, || {
        build();
    });
    let t_fwd = best_of(args.runs, || {
        net.step(&input, Some(&vector), None).expect("forward");
    });
    let t_train = best_of(args.runs, || {
        let (out, _) = net.step(&input, Some(&vector), None).expect("forward");
        let loss = out.mean.sqr().unwrap().sum_all().unwrap();
        loss.backward().expect("backward");
    });
    let rate = |t: f64| args.batch as f64 / t;
    println!(
        "kernel maps        {:8.1} ms  {:8.1} samples/s",
        t_maps * 1e3,
        rate(t_maps)
    );
    println!(
        "forward            {:8.1} ms  {:8.1} samples/s",
        t_fwd * 1e3,
        rate(t_fwd)
    );
    println!(
        "forward + backward {:8.1} ms  {:8.1} samples/s",
        t_train * 1e3,
        rate(t_train)
    );
    println!(
        "maps + forward     {:8.1} ms  {:8.1} samples/s (acting)",
        (t_maps + t_fwd) * 1e3,
        rate(t_maps + t_fwd)
    );
}
