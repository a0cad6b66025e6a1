//! Control steps per second of the Shadow Hand + cube scene on Rapier, for several settings.
//!
//! `cargo run --release -p inhand-rapier --example rapier_throughput [-- STEPS]`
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
    sim.contacts(&mut contacts);
    println!(
        "{label:<44} {:>7.0} steps/s (CPU) {:>7.0} steps/s (wall) {:>7.1} µs/physics step (CPU)  {} contacts",
        steps as f64 / cpu,
        steps as f64 / wall,
        cpu / (steps as f64 * substeps) * 1e6,
        contacts.len()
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
    measure("default (4 iterations)", 4, &default, steps);
    measure("1 iteration", 1, &default, steps);
    measure("2 iterations", 2, &default, steps);
    let pgs = RapierTuning {
        iterations: IterationMapping::PgsIterations,
        ..default.clone()
    };
    measure("4 PGS iterations, 1 substep", 4, &pgs, steps);
    measure("1 PGS iteration, 1 substep", 1, &pgs, steps);
    measure(
        "4 iterations, CCD off",
        4,
        &RapierTuning {
            max_ccd_substeps: 0,
            ..default.clone()
        },
        steps,
    );
    measure(
        "4 iterations, contact recycling on (5 cm)",
        4,
        &RapierTuning {
            contact_recycling: true,
            ..default.clone()
        },
        steps,
    );
    measure(
        "4 iterations, contact clustering off",
        4,
        &RapierTuning {
            contact_clustering: false,
            ..default.clone()
        },
        steps,
    );
}
