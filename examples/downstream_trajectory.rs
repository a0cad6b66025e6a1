//! A short scripted trajectory of the built-in hand scenes on every compiled backend, printed
//! as JSON (one object per scene and backend: the engine build, then every control step's
//! joint positions in rad, each `f64` printed so that it parses back to the same bits).
//!
//! `scripts/test_downstream.sh` builds this same file twice: as an example of this repository,
//! and as the `main.rs` of a crate outside it that depends on inhand by path, as a user's crate
//! would. It then checks that the two agree bit for bit on the same engine builds, and that the
//! published rapier3d stays within tolerance of the patched one.
//!
//! ```text
//! cargo run --release --example downstream_trajectory [--features mujoco]
//! ```

use inhand::backends::{backend_builds, compiled_backends, factory};
use inhand::core::layout::ModelLayout;
use inhand::core::trajectory::open_close_targets;
use inhand::scenes::BuiltinScene;

/// Control steps per scene: two open/close sweeps of the fingers at the scene's control rate.
const SECONDS: f64 = 2.0;
const SWEEP_PERIOD_S: f64 = 1.0;
const CLOSURE: f64 = 0.6;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut records = Vec::new();
    for scene_name in ["hand", "up"] {
        let scene = BuiltinScene::from_name(scene_name)?.scene();
        let layout = ModelLayout::new(&scene);
        let period_s = scene.options.control_period_s();
        let steps = (SECONDS / period_s).round() as usize;
        for backend in compiled_backends() {
            let mut sim = factory(backend)?(&scene)?;
            let mut joints_rad = vec![0.0; layout.joint_names.len()];
            let mut rows = Vec::with_capacity(steps);
            for step in 0..steps {
                let targets =
                    open_close_targets(&layout, step as f64 * period_s, SWEEP_PERIOD_S, CLOSURE);
                sim.set_actuator_targets(&targets)?;
                sim.step()?;
                sim.joint_positions(&mut joints_rad);
                let values: Vec<String> = joints_rad.iter().map(|q| format!("{q:?}")).collect();
                rows.push(format!("[{}]", values.join(",")));
            }
            records.push(format!(
                "{{\"scene\":\"{scene_name}\",\"backend\":\"{backend}\",\"engines\":\"{}\",\"joint_positions_rad\":[{}]}}",
                backend_builds(),
                rows.join(",")
            ));
        }
    }
    println!("[{}]", records.join(",\n"));
    Ok(())
}
