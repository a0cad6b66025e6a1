//! Validation of user-supplied states.

use inhand_core::math::is_finite_vec;
use inhand_core::{ModelLayout, SimError, SimState};

/// Checks a state's lengths and that every number in it is finite (quaternions unit).
pub fn check_state(layout: &ModelLayout, state: &SimState) -> Result<(), SimError> {
    let len = |what: &'static str, expected: usize, got: usize| {
        if expected == got {
            Ok(())
        } else {
            Err(SimError::WrongLength {
                what,
                expected,
                got,
            })
        }
    };
    let nj = layout.num_joints();
    len("joint positions", nj, state.joint_positions_rad.len())?;
    len("joint velocities", nj, state.joint_velocities_rad_s.len())?;
    len(
        "free bodies",
        layout.free_bodies.len(),
        state.free_bodies.len(),
    )?;
    let finite = |what: &'static str, values: &[f64]| {
        for (i, &value) in values.iter().enumerate() {
            if !value.is_finite() {
                return Err(SimError::NotFinite {
                    what,
                    index: i,
                    name: layout.joint_names[i].clone(),
                    value,
                });
            }
        }
        Ok(())
    };
    finite("joint positions", &state.joint_positions_rad)?;
    finite("joint velocities", &state.joint_velocities_rad_s)?;
    for (i, fb) in state.free_bodies.iter().enumerate() {
        let q = fb.pose.rotation;
        let ok = is_finite_vec(fb.pose.position_m)
            && is_finite_vec(fb.twist.linear_m_s)
            && is_finite_vec(fb.twist.angular_rad_s)
            && [q.x, q.y, q.z, q.w].iter().all(|v| v.is_finite())
            && (q.length() - 1.0).abs() < 1e-3;
        if !ok {
            return Err(SimError::NotFinite {
                what: "free body state",
                index: i,
                name: layout.body_names[layout.free_bodies[i]].clone(),
                value: f64::NAN,
            });
        }
    }
    if !state.time_s.is_finite() {
        return Err(SimError::NotFinite {
            what: "time",
            index: 0,
            name: "time_s".into(),
            value: state.time_s,
        });
    }
    Ok(())
}
