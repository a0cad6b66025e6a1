//! Exact reproducibility: identical runs, save/restore, cold restores.

use inhand_assets::scenes::{hand_scene, HandSceneConfig};
use inhand_core::{SimState, Simulator};
use inhand_rapier::RapierSimulator;

fn hand() -> RapierSimulator {
    let scene = hand_scene(&HandSceneConfig::palm_up_with_cube());
    RapierSimulator::new(&scene).expect("hand scene builds")
}

/// A deterministic, moving target pattern inside each actuator's range.
fn targets(sim: &RapierSimulator, step: usize) -> Vec<f64> {
    sim.layout()
        .actuator_target_ranges_rad
        .iter()
        .enumerate()
        .map(|(a, &[lo, hi])| {
            let phase = 0.37 * step as f64 + a as f64;
            lo + (hi - lo) * (0.5 + 0.4 * phase.sin())
        })
        .collect()
}

/// Visible state as raw bits, for exact comparison.
fn bits(s: &SimState) -> Vec<u64> {
    let mut out: Vec<u64> = vec![s.time_s.to_bits()];
    out.extend(s.joint_positions_rad.iter().map(|v| v.to_bits()));
    out.extend(s.joint_velocities_rad_s.iter().map(|v| v.to_bits()));
    for fb in &s.free_bodies {
        let p = fb.pose;
        for v in [
            p.position_m.x,
            p.position_m.y,
            p.position_m.z,
            p.rotation.x,
            p.rotation.y,
            p.rotation.z,
            p.rotation.w,
            fb.twist.linear_m_s.x,
            fb.twist.linear_m_s.y,
            fb.twist.linear_m_s.z,
            fb.twist.angular_rad_s.x,
            fb.twist.angular_rad_s.y,
            fb.twist.angular_rad_s.z,
        ] {
            out.push(v.to_bits());
        }
    }
    out
}

/// Runs `steps` control steps from the simulator's current state, starting the target pattern
/// at `from`; returns the visible state bits after each step.
fn run(sim: &mut RapierSimulator, from: usize, steps: usize) -> Vec<Vec<u64>> {
    (from..from + steps)
        .map(|k| {
            let t = targets(sim, k);
            sim.set_actuator_targets(&t).expect("targets");
            sim.step().expect("stable");
            bits(&sim.state())
        })
        .collect()
}

#[test]
fn same_inputs_give_identical_runs() {
    let (mut a, mut b) = (hand(), hand());
    assert_eq!(run(&mut a, 0, 40), run(&mut b, 0, 40));
}

#[test]
fn save_and_restore_is_bit_identical() {
    let mut sim = hand();
    // Let the cube land in the hand so the snapshot holds live contacts.
    run(&mut sim, 0, 30);
    let mut contacts = Vec::new();
    sim.contacts(&mut contacts);
    assert!(!contacts.is_empty(), "the cube should touch the hand");
    let saved = sim.state();
    assert!(!saved.engine_cache.is_empty());
    let first = run(&mut sim, 30, 30);
    sim.set_state(&saved).expect("restore");
    assert_eq!(bits(&sim.state()), bits(&saved));
    let second = run(&mut sim, 30, 30);
    assert_eq!(first, second);
}

#[test]
fn cold_restore_is_a_function_of_the_state_alone() {
    let mut sim = hand();
    run(&mut sim, 0, 30);
    let mut cold = sim.state();
    cold.engine_cache.clear();
    // Two different histories, then the same cold restore.
    let mut other = hand();
    run(&mut other, 100, 45);
    sim.set_state(&cold).expect("restore");
    other.set_state(&cold).expect("restore");
    assert_eq!(bits(&sim.state()), bits(&cold));
    assert_eq!(run(&mut sim, 30, 20), run(&mut other, 30, 20));
}

#[test]
fn an_edited_state_does_not_reuse_a_stale_cache() {
    let mut sim = hand();
    run(&mut sim, 0, 10);
    let mut edited = sim.state();
    edited.joint_positions_rad[5] += 0.1;
    sim.set_state(&edited).expect("restore");
    let mut q = vec![0.0; sim.layout().num_joints()];
    sim.joint_positions(&mut q);
    // Rapier stores coordinates in f32.
    assert_eq!(q[5], edited.joint_positions_rad[5] as f32 as f64);
    // Garbage in the cache is ignored, not trusted.
    edited.engine_cache = vec![1.0, 2.0, 3.0];
    sim.set_state(&edited).expect("restore ignores garbage");
}
