//! Stepping, restoring and bit-level comparison helpers shared by the checks.

use super::*;

// ---------------------------------------------------------------------------------------------
// Helpers
// ---------------------------------------------------------------------------------------------

pub(super) fn build(factory: Factory, scene: &Scene) -> Box<dyn Simulator> {
    match factory(scene) {
        Ok(sim) => sim,
        Err(e) => panic!("the backend cannot build the scene `{}`: {e}", scene.name),
    }
}

pub(super) fn steps_for(sim: &dyn Simulator, seconds: f64) -> usize {
    (seconds / sim.scene().options.control_period_s()).round() as usize
}

pub(super) fn step_ok(sim: &mut dyn Simulator, what: &str) {
    if let Err(e) = sim.step() {
        panic!("{}: step failed during {what}: {e}", sim.backend_name());
    }
}

pub(super) fn run_for(sim: &mut dyn Simulator, seconds: f64, what: &str) {
    for _ in 0..steps_for(sim, seconds) {
        step_ok(sim, what);
    }
}

pub(super) fn set_state_ok(sim: &mut dyn Simulator, state: &SimState, what: &str) {
    if let Err(e) = sim.set_state(state) {
        panic!("{}: set_state rejected {what}: {e}", sim.backend_name());
    }
}

pub(super) fn push_vec(out: &mut Vec<u64>, v: DVec3) {
    out.extend([v.x, v.y, v.z].map(f64::to_bits));
}

pub(super) fn push_quat(out: &mut Vec<u64>, q: DQuat) {
    out.extend([q.x, q.y, q.z, q.w].map(f64::to_bits));
}

/// Every number of a state as bits (so that `-0.0 ≠ 0.0` and NaNs compare too).
pub fn state_bits(s: &SimState) -> Vec<u64> {
    let mut out = vec![s.time_s.to_bits()];
    for values in [
        &s.joint_positions_rad,
        &s.joint_velocities_rad_s,
        &s.actuator_targets_rad,
        &s.engine_cache,
    ] {
        out.push(values.len() as u64);
        out.extend(values.iter().map(|v| v.to_bits()));
    }
    out.push(s.free_bodies.len() as u64);
    for fb in &s.free_bodies {
        push_vec(&mut out, fb.pose.position_m);
        push_quat(&mut out, fb.pose.rotation);
        push_vec(&mut out, fb.twist.linear_m_s);
        push_vec(&mut out, fb.twist.angular_rad_s);
    }
    out.push(s.ball_joints.len() as u64);
    for ball in &s.ball_joints {
        push_quat(&mut out, ball.rotation);
        push_vec(&mut out, ball.angular_velocity_rad_s);
    }
    out
}

/// Names the first field in which two states differ bit-wise (`None` when identical).
pub fn state_difference(a: &SimState, b: &SimState) -> Option<String> {
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    let field = |what: &str, x: &[f64], y: &[f64]| {
        if x.len() != y.len() {
            return Some(format!("{what}: {} vs {} values", x.len(), y.len()));
        }
        let i = bits(x).iter().zip(bits(y)).position(|(p, q)| *p != q)?;
        Some(format!("{what}[{i}]: {:e} vs {:e}", x[i], y[i]))
    };
    if a.time_s.to_bits() != b.time_s.to_bits() {
        return Some(format!("time_s: {} vs {}", a.time_s, b.time_s));
    }
    field(
        "joint_positions_rad",
        &a.joint_positions_rad,
        &b.joint_positions_rad,
    )
    .or_else(|| {
        field(
            "joint_velocities_rad_s",
            &a.joint_velocities_rad_s,
            &b.joint_velocities_rad_s,
        )
    })
    .or_else(|| {
        field(
            "actuator_targets_rad",
            &a.actuator_targets_rad,
            &b.actuator_targets_rad,
        )
    })
    .or_else(|| {
        let one = |s: &SimState| {
            let mut out = Vec::new();
            for fb in &s.free_bodies {
                out.extend(fb.pose.position_m.to_array());
                let q = fb.pose.rotation;
                out.extend([q.x, q.y, q.z, q.w]);
                out.extend(fb.twist.linear_m_s.to_array());
                out.extend(fb.twist.angular_rad_s.to_array());
            }
            out
        };
        field(
            "free bodies (position, xyzw, linear, angular per body)",
            &one(a),
            &one(b),
        )
    })
    .or_else(|| {
        let one = |s: &SimState| {
            let mut out = Vec::new();
            for ball in &s.ball_joints {
                let q = ball.rotation;
                out.extend([q.x, q.y, q.z, q.w]);
                out.extend(ball.angular_velocity_rad_s.to_array());
            }
            out
        };
        field("ball joints (xyzw, angular per joint)", &one(a), &one(b))
    })
    .or_else(|| field("engine_cache", &a.engine_cache, &b.engine_cache))
}

/// Everything a task can read after a step, as bits: the state, body and site poses and
/// twists, joint readouts, actuator torques and contacts.
pub(super) fn readout_bits(sim: &dyn Simulator) -> Vec<u64> {
    let layout = sim.layout();
    let mut out = state_bits(&sim.state());
    let mut buf = vec![0.0; layout.num_joints()];
    sim.joint_positions(&mut buf);
    out.extend(buf.iter().map(|v| v.to_bits()));
    sim.joint_velocities(&mut buf);
    out.extend(buf.iter().map(|v| v.to_bits()));
    let mut tau = vec![0.0; layout.num_actuators()];
    sim.actuator_torques(&mut tau);
    out.extend(tau.iter().map(|v| v.to_bits()));
    for b in 0..layout.body_names.len() {
        let (p, t) = (sim.body_pose(b), sim.body_twist(b));
        push_vec(&mut out, p.position_m);
        push_quat(&mut out, p.rotation);
        push_vec(&mut out, t.linear_m_s);
        push_vec(&mut out, t.angular_rad_s);
    }
    for s in 0..layout.site_names.len() {
        let (p, t) = (sim.site_pose(s), sim.site_twist(s));
        push_vec(&mut out, p.position_m);
        push_quat(&mut out, p.rotation);
        push_vec(&mut out, t.linear_m_s);
    }
    let mut contacts = Vec::new();
    sim.contacts(&mut contacts);
    out.push(contacts.len() as u64);
    for c in &contacts {
        out.extend([c.geom_a as u64, c.geom_b as u64]);
        push_vec(&mut out, c.position_m);
        push_vec(&mut out, c.normal);
        out.extend([c.depth_m.to_bits(), c.normal_force_n.to_bits()]);
    }
    out
}

/// Runs `steps` wiggle steps from step index `from`, returning the readouts after each.
pub(super) fn wiggle_run(sim: &mut dyn Simulator, from: usize, steps: usize) -> Vec<Vec<u64>> {
    (from..from + steps)
        .map(|k| {
            let targets = wiggle_targets(sim.layout(), k);
            if let Err(e) = sim.set_actuator_targets(&targets) {
                panic!("{}: wiggle targets rejected: {e}", sim.backend_name());
            }
            step_ok(sim, "the wiggle run");
            readout_bits(sim)
        })
        .collect()
}

/// Changes one thing of a value (a test case).
pub(super) type Mutate<T> = fn(&mut T);
/// Says whether an error is the expected kind.
pub(super) type ErrorKind = fn(&SimError) -> bool;

pub(super) fn first_difference(a: &[Vec<u64>], b: &[Vec<u64>]) -> Option<(usize, usize)> {
    for (step, (x, y)) in a.iter().zip(b).enumerate() {
        if x != y {
            let at = x.iter().zip(y).position(|(p, q)| p != q).unwrap_or(x.len());
            return Some((step, at));
        }
    }
    (a.len() != b.len()).then_some((a.len().min(b.len()), 0))
}

pub(super) fn all_finite(s: &SimState) -> bool {
    let fb = s.free_bodies.iter().all(|f| {
        let q = f.pose.rotation;
        crate::math::is_finite_vec(f.pose.position_m)
            && [q.x, q.y, q.z, q.w].iter().all(|v| v.is_finite())
            && crate::math::is_finite_vec(f.twist.linear_m_s)
            && crate::math::is_finite_vec(f.twist.angular_rad_s)
    });
    let balls = s.ball_joints.iter().all(|b| {
        let q = b.rotation;
        [q.x, q.y, q.z, q.w].iter().all(|v| v.is_finite())
            && crate::math::is_finite_vec(b.angular_velocity_rad_s)
    });
    fb && balls
        && s.time_s.is_finite()
        && s.joint_positions_rad.iter().all(|v| v.is_finite())
        && s.joint_velocities_rad_s.iter().all(|v| v.is_finite())
        && s.actuator_targets_rad.iter().all(|v| v.is_finite())
}
