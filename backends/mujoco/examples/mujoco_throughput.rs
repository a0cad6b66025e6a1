//! Control-step throughput of `MujocoSimulator::step` against bare `mj_step` on the same model.
//!
//! `cargo run --release -p inhand-mujoco --example mujoco_throughput [control_steps_per_round]`
//!
//! Both runs start from the same saved state (cube resting in the palm, hand at its zero
//! targets), so they integrate the same physics; rounds alternate and the best of each is
//! reported (15 rounds), which filters out noise from other processes. Each round also checks
//! that the two runs end in the identical state, so they did the same work.

use std::time::Instant;

use inhand_assets::scenes::{hand_scene, HandSceneConfig};
use inhand_core::Simulator;
use inhand_mujoco::MujocoSimulator;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let control_steps: usize = match std::env::args().nth(1) {
        Some(s) => s.parse()?,
        None => 500,
    };
    let scene = hand_scene(&HandSceneConfig::palm_up_with_cube());
    let substeps = scene.options.substeps as usize;
    let mut sim = MujocoSimulator::new(&scene)?;
    let targets = vec![0.0; sim.layout().num_actuators()];
    // Let the cube land first: measure steady in-hand contact, the common case.
    for _ in 0..60 {
        sim.set_actuator_targets(&targets)?;
        sim.step()?;
    }
    let start = sim.state();

    let mut best_raw = f64::INFINITY;
    let mut best_wrapped = f64::INFINITY;
    for _round in 0..15 {
        sim.set_state(&start)?;
        let t = Instant::now();
        sim.step_raw(control_steps * substeps);
        best_raw = best_raw.min(t.elapsed().as_secs_f64());

        sim.set_state(&start)?;
        let t = Instant::now();
        for _ in 0..control_steps {
            sim.set_actuator_targets(&targets)?;
            sim.step()?;
        }
        best_wrapped = best_wrapped.min(t.elapsed().as_secs_f64());
        let after_wrapped = sim.state();
        sim.set_state(&start)?;
        sim.step_raw(control_steps * substeps);
        if sim.state() != after_wrapped {
            return Err("raw and wrapped runs diverged: the comparison would be unfair".into());
        }
    }
    let raw_mj_steps_per_s = (control_steps * substeps) as f64 / best_raw;
    let raw_control_rate = raw_mj_steps_per_s / substeps as f64;
    let control_steps_per_s = control_steps as f64 / best_wrapped;
    println!(
        "scene: {} ({} substeps of {} s)",
        scene.name, substeps, scene.options.timestep_s
    );
    println!("raw mj_step:            {raw_mj_steps_per_s:10.0} steps/s");
    println!("raw rate / substeps:    {raw_control_rate:10.0} control steps/s");
    println!("Simulator::step:        {control_steps_per_s:10.0} control steps/s");
    println!(
        "ratio (>= 0.9 wanted):  {:10.3}",
        control_steps_per_s / raw_control_rate
    );
    Ok(())
}
