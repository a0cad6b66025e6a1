//! The same scripted policy on Rapier and MuJoCo gives statistically comparable episode
//! statistics.

mod common;

use inhand_tasks::throughput::wave_actions;
use inhand_tasks::{HandVecEnv, SimulatorFactory, TaskConfig, TaskKind};

/// Per-step samples of the object's height and its distance from the middle fingertip.
struct Stats {
    heights_m: Vec<f64>,
    fingertip_distances_m: Vec<f64>,
    falls: u64,
    episodes: u64,
}

fn run(kind: TaskKind, factory: SimulatorFactory) -> Stats {
    let mut config = TaskConfig::new(kind);
    config.termination.max_episode_steps = 40;
    let n = 6;
    let mut env = HandVecEnv::new(config, factory, vec![common::cube()], n, 2).unwrap();
    env.reset_with_seed(5).unwrap();
    let mut actions = vec![0.0f32; n * 20];
    let mut s = Stats {
        heights_m: Vec::new(),
        fingertip_distances_m: Vec::new(),
        falls: 0,
        episodes: 0,
    };
    for step in 0..80 {
        wave_actions(step, n, &mut actions);
        env.step_actions(&actions).unwrap();
        for inst in env.instances() {
            let (com, _) = inst.object_pose();
            let raw = inst.raw_state();
            s.heights_m.push(com.z);
            // Distance from the middle fingertip: how far the object is from the fingers.
            s.fingertip_distances_m
                .push((com - raw.fingertip_positions_m[1]).length());
        }
    }
    let st = env.stats();
    s.falls = st.falls;
    s.episodes = st.episodes;
    assert_eq!(st.instabilities, 0);
    s
}

fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len() as f64
}

#[test]
fn scripted_policy_statistics_agree_between_engines() {
    for kind in [TaskKind::Up, TaskKind::DownTable] {
        let r = run(kind, common::rapier());
        let m = run(kind, common::mujoco());
        // Both start from the same seeded resets; the contact models differ, so compare the
        // distributions' means with a tolerance of a few millimetres to a centimetre.
        let (hr, hm) = (mean(&r.heights_m), mean(&m.heights_m));
        assert!(
            (hr - hm).abs() < 0.012,
            "{kind}: mean object height {hr:.4} vs {hm:.4}"
        );
        let (dr, dm) = (
            mean(&r.fingertip_distances_m),
            mean(&m.fingertip_distances_m),
        );
        assert!(
            (dr - dm).abs() < 0.02,
            "{kind}: mean fingertip distance {dr:.4} vs {dm:.4}"
        );
        let (fr, fm) = (
            r.falls as f64 / r.episodes.max(1) as f64,
            m.falls as f64 / m.episodes.max(1) as f64,
        );
        assert!(
            (fr - fm).abs() <= 0.5,
            "{kind}: fall rates {fr:.2} vs {fm:.2}"
        );
        eprintln!(
            "{kind}: height {hr:.4}/{hm:.4} m, fingertip distance {dr:.4}/{dm:.4} m, falls {}/{} of {}/{} episodes",
            r.falls, m.falls, r.episodes, m.episodes
        );
    }
}
