//! Control-step throughput of `MujocoSimulator::step` against bare `mj_step` on the same model.
//!
//! `cargo run --release -p inhand-mujoco --example mujoco_throughput [pairs] [control_steps]`
//!
//! Both runs start from the same saved state (cube resting in the palm, hand at its zero
//! targets), so they integrate the same physics; the first pair checks that they end in the
//! identical state. Raw and wrapped chunks alternate (`pairs` times, `control_steps` each), so
//! load from other processes hits both alike. Times are this thread's CPU time
//! (`CLOCK_THREAD_CPUTIME_ID`), which does not count time spent descheduled by other
//! processes; the median of the per-pair ratios is reported along with the ratio of totals.

use inhand_assets::scenes::{hand_scene, HandSceneConfig};
use inhand_core::Simulator;
use inhand_mujoco::MujocoSimulator;

fn arg(i: usize, default: usize) -> Result<usize, Box<dyn std::error::Error>> {
    Ok(match std::env::args().nth(i) {
        Some(s) => s.parse()?,
        None => default,
    })
}

/// CPU time consumed by the calling thread, s.
fn thread_cpu_s() -> f64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid, writable timespec; the clock id is a constant Linux supports.
    let rc = unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) };
    assert_eq!(rc, 0, "clock_gettime(CLOCK_THREAD_CPUTIME_ID) failed");
    ts.tv_sec as f64 + ts.tv_nsec as f64 * 1e-9
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let pairs = arg(1, 200)?;
    let control_steps = arg(2, 25)?;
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

    let (mut raw_total, mut wrapped_total) = (0.0, 0.0);
    let mut ratios = Vec::with_capacity(pairs);
    for pair in 0..pairs {
        sim.set_state(&start)?;
        let t = thread_cpu_s();
        sim.step_raw(control_steps * substeps);
        let raw = thread_cpu_s() - t;
        let after_raw = (pair == 0).then(|| sim.state());

        sim.set_state(&start)?;
        let t = thread_cpu_s();
        for _ in 0..control_steps {
            sim.set_actuator_targets(&targets)?;
            sim.step()?;
        }
        let wrapped = thread_cpu_s() - t;
        if let Some(after_raw) = after_raw {
            if sim.state() != after_raw {
                return Err("raw and wrapped runs diverged: the comparison would be unfair".into());
            }
        }
        raw_total += raw;
        wrapped_total += wrapped;
        ratios.push(raw / wrapped);
    }
    ratios.sort_by(f64::total_cmp);
    let median = ratios[ratios.len() / 2];
    let n = (pairs * control_steps) as f64;
    let raw_mj_steps_per_s = n * substeps as f64 / raw_total;
    let raw_control_rate = raw_mj_steps_per_s / substeps as f64;
    let control_steps_per_s = n / wrapped_total;
    println!(
        "scene: {} ({} substeps of {:.6} s), {pairs} pairs x {control_steps} control steps",
        scene.name, substeps, scene.options.timestep_s
    );
    println!("raw mj_step:              {raw_mj_steps_per_s:10.0} steps/s (per CPU-second)");
    println!("raw rate / substeps:      {raw_control_rate:10.0} control steps/s");
    println!("Simulator::step:          {control_steps_per_s:10.0} control steps/s");
    println!(
        "ratio of totals:          {:10.3}",
        control_steps_per_s / raw_control_rate
    );
    println!("median per-pair ratio:    {median:10.3}   (>= 0.9 wanted)");

    // Domain randomization cost: a mass change recomputes MuJoCo's constants (mj_setConst).
    let nominal = sim.dynamics();
    let mut heavier = nominal.clone();
    for m in &mut heavier.body_mass_kg {
        *m *= 1.1;
    }
    let calls = 50;
    let t = thread_cpu_s();
    for k in 0..calls {
        sim.set_dynamics(if k % 2 == 0 { &heavier } else { &nominal })?;
    }
    let per_call_us = (thread_cpu_s() - t) / calls as f64 * 1e6;
    println!("set_dynamics (masses):    {per_call_us:10.1} us per call");
    Ok(())
}
