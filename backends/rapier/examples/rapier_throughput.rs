//! Control steps per second of the Shadow Hand + cube scene on Rapier, for several settings.
//!
//! `cargo run --release -p inhand-rapier --example rapier_throughput [-- STEPS [LABEL_FILTER]]`
//!
//! Targets follow a deterministic sweep inside each actuator's range so that fingers move and
//! the cube stays in contact. Each row reports control steps/s (one control step = 4 physics
//! steps at the default 240 Hz) and µs per physics step.

use std::time::Instant;

use inhand_assets::scenes::{hand_scene, HandSceneConfig};
use inhand_core::Simulator;
use inhand_rapier::{IterationMapping, RapierSimulator, RapierTuning};

fn targets(sim: &RapierSimulator, step: usize) -> Vec<f64> {
    sim.layout()
        .actuator_target_ranges_rad
        .iter()
        .enumerate()
        .map(|(a, &[lo, hi])| {
            let phase = 0.05 * step as f64 + a as f64;
            lo + (hi - lo) * (0.5 + 0.3 * phase.sin())
        })
        .collect()
}

/// CPU time of this thread, s (Linux `schedstat`), so that timings survive a busy machine.
fn thread_cpu_s() -> Option<f64> {
    let text = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
    let ns: f64 = text.split_whitespace().next()?.parse().ok()?;
    Some(ns * 1e-9)
}

fn measure(label: &str, iterations: u32, tuning: &RapierTuning, steps: usize) {
    // Optional second argument: only run rows whose label contains it (for profiling).
    if let Some(filter) = std::env::args().nth(2) {
        if !label.contains(&filter) {
            return;
        }
    }
    let mut scene = hand_scene(&HandSceneConfig::palm_up_with_cube());
    scene.options.solver_iterations = iterations;
    let substeps = scene.options.substeps as f64;
    let mut sim = match RapierSimulator::with_tuning(&scene, tuning) {
        Ok(sim) => sim,
        Err(e) => {
            eprintln!("{label}: {e}");
            return;
        }
    };
    // Warm up: let the cube land.
    for k in 0..30 {
        let t = targets(&sim, k);
        if sim
            .set_actuator_targets(&t)
            .and_then(|_| sim.step())
            .is_err()
        {
            eprintln!("{label}: unstable during warm-up");
            return;
        }
    }
    let mut contacts = Vec::new();
    let start = Instant::now();
    let cpu_start = thread_cpu_s();
    for k in 30..30 + steps {
        let t = targets(&sim, k);
        if sim
            .set_actuator_targets(&t)
            .and_then(|_| sim.step())
            .is_err()
        {
            eprintln!("{label}: unstable at step {k}");
            return;
        }
    }
    let wall = start.elapsed().as_secs_f64();
    let cpu = match (cpu_start, thread_cpu_s()) {
        (Some(a), Some(b)) => b - a,
        _ => wall,
    };
    // Contact quality, untimed: deepest penetration and mean contact count over 120 steps.
    let (mut deepest_m, mut count) = (0.0f64, 0usize);
    for k in 30 + steps..150 + steps {
        let t = targets(&sim, k);
        if sim
            .set_actuator_targets(&t)
            .and_then(|_| sim.step())
            .is_err()
        {
            break;
        }
        sim.contacts(&mut contacts);
        count += contacts.len();
        deepest_m = contacts.iter().fold(deepest_m, |d, c| d.max(c.depth_m));
    }
    let snap_start = Instant::now();
    let mut cache_len = 0;
    for _ in 0..20 {
        cache_len = sim.state().engine_cache.len();
    }
    let state_ms = snap_start.elapsed().as_secs_f64() / 20.0 * 1e3;
    if label.starts_with("default:") {
        println!("state() with snapshot: {state_ms:.2} ms, engine_cache {cache_len} f64");
    }
    println!(
        "{label:<40} {:>6.0} steps/s (CPU) {:>6.0} (wall) {:>6.1} µs/physics step (CPU)  {:>5.1} contacts, max depth {:.2} mm",
        steps as f64 / cpu,
        steps as f64 / wall,
        cpu / (steps as f64 * substeps) * 1e6,
        count as f64 / 120.0,
        deepest_m * 1e3
    );
}

fn main() {
    let steps: usize = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(600);
    let default = RapierTuning::default();
    println!(
        "Shadow Hand + cube, 240 Hz physics, 4 substeps per control step, {steps} control steps"
    );
    measure("default: 4 PGS iterations, 1 substep", 4, &default, steps);
    measure("1 PGS iteration, 1 substep", 1, &default, steps);
    measure("8 PGS iterations, 1 substep", 8, &default, steps);
    let substeps = RapierTuning {
        iterations: IterationMapping::Substeps,
        ..default.clone()
    };
    measure("4 Rapier substeps", 4, &substeps, steps);
    measure("2 Rapier substeps", 2, &substeps, steps);
    measure(
        "default, CCD off",
        4,
        &RapierTuning {
            max_ccd_substeps: 0,
            ..default.clone()
        },
        steps,
    );
    measure(
        "default, contact recycling on (5 cm)",
        4,
        &RapierTuning {
            contact_recycling: true,
            ..default.clone()
        },
        steps,
    );
    measure(
        "default, contact clustering off",
        4,
        &RapierTuning {
            contact_clustering: false,
            ..default.clone()
        },
        steps,
    );
}
