//! MuJoCo control-step throughput against bare `mj_step` on the same compiled model.
//!
//! `cargo bench --features mujoco --bench mujoco_step`
//!
//! Compare `control_step` with `raw_mj_step_x_substeps`: the wrapper's overhead (target
//! checks, warning counters, finiteness check, readout refresh) is their ratio. The example
//! `cargo run --release -p inhand-mujoco --example mujoco_throughput` prints the ratio directly.

use criterion::{criterion_group, criterion_main, Criterion};
use inhand_assets::scenes::{hand_scene, HandSceneConfig};
use inhand_core::Simulator;
use inhand_mujoco::MujocoSimulator;

fn settled_hand() -> MujocoSimulator {
    let scene = hand_scene(&HandSceneConfig::palm_up_with_cube());
    let mut sim = MujocoSimulator::new(&scene).expect("hand scene builds");
    for _ in 0..60 {
        sim.step().expect("stable");
    }
    sim
}

fn bench(c: &mut Criterion) {
    let mut group = c.benchmark_group("mujoco_hand_cube");
    let mut sim = settled_hand();
    let start = sim.state();
    let substeps = sim.scene().options.substeps as usize;
    let targets = vec![0.0; sim.layout().num_actuators()];
    let mut count = 0usize;
    group.bench_function("raw_mj_step_x_substeps", |b| {
        b.iter(|| {
            // Restart now and then so both runs integrate the same settled physics.
            count += 1;
            if count % 1000 == 0 {
                sim.set_state(&start).expect("restore");
            }
            sim.step_raw(substeps)
        })
    });
    sim.set_state(&start).expect("restore");
    group.bench_function("control_step", |b| {
        b.iter(|| {
            count += 1;
            if count % 1000 == 0 {
                sim.set_state(&start).expect("restore");
            }
            sim.set_actuator_targets(&targets).expect("valid targets");
            sim.step().expect("stable")
        })
    });
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
