//! Cross-engine comparison: the same scripted actuator targets on two simulators of one
//! scene, step by step, and the deviation of every joint and body between them. The facade
//! picks the engines by name (`inhand::compare_engines`); the CLI's `compare` prints the
//! report, the Python package returns it as a dict, and the cross-engine tests bound it.

use std::fmt;
use std::io::Write;

use thiserror::Error;

use crate::math::rotation_distance_rad;
use crate::trajectory::open_close_targets;
use crate::{Scene, SimError, Simulator};

/// Why a comparison could not run.
#[derive(Debug, Error)]
pub enum CompareError {
    /// A setting is out of its range.
    #[error("{0}")]
    Settings(String),
    /// A simulator failed to step.
    #[error("stepping {backend} at t = {time_s:.3} s: {source}")]
    Step {
        /// The backend's name.
        backend: String,
        /// Simulated time of the failed step, s.
        time_s: f64,
        /// The engine's error.
        source: SimError,
    },
    /// A simulator refused the scripted targets.
    #[error(transparent)]
    Sim(#[from] SimError),
    /// The per-step series could not be written.
    #[error("writing the comparison series: {0}")]
    Io(#[from] std::io::Error),
}

/// What a comparison runs.
#[derive(Clone, Copy, Debug)]
pub struct CompareSettings {
    /// Simulated duration, s, in (0, 86 400].
    pub seconds: f64,
    /// Period of the scripted open/close sweep, s.
    pub sweep_period_s: f64,
    /// How far the sweep closes, as a fraction of each target range, in [0, 1].
    pub closure: f64,
}

impl Default for CompareSettings {
    fn default() -> Self {
        Self {
            seconds: 4.0,
            sweep_period_s: 2.0,
            closure: 0.6,
        }
    }
}

impl CompareSettings {
    /// The settings are in range (each error names the setting).
    pub fn check(&self) -> Result<(), CompareError> {
        if !(self.seconds.is_finite() && self.seconds > 0.0 && self.seconds <= 86_400.0) {
            return Err(CompareError::Settings(format!(
                "seconds = {}: the simulated duration must lie in (0, 86400] s",
                self.seconds
            )));
        }
        if !(self.sweep_period_s.is_finite() && self.sweep_period_s > 0.0) {
            return Err(CompareError::Settings(format!(
                "sweep period = {}: it must be finite and > 0 s",
                self.sweep_period_s
            )));
        }
        if !(0.0..=1.0).contains(&self.closure) {
            return Err(CompareError::Settings(format!(
                "closure = {}: a fraction of the target range, in [0, 1]",
                self.closure
            )));
        }
        Ok(())
    }
}

/// One joint's deviation between the engines, in the joint's unit (for a ball joint, after
/// the scalar joints: the angle between the two engines' rotations, rad).
#[derive(Clone, Debug)]
pub struct JointDeviation {
    /// Joint name.
    pub name: String,
    /// `rad` or `m`.
    pub unit: &'static str,
    /// Largest deviation over the control steps.
    pub max: f64,
    /// Root-mean-square deviation over the control steps.
    pub rms: f64,
    /// The joint's servo stiffness (N·m/rad, or N/m); `None` unactuated.
    pub servo_kp: Option<f64>,
    /// The joint's servo damping (N·m·s/rad, or N·s/m); `None` unactuated.
    pub servo_kd: Option<f64>,
}

/// One body's deviation between the engines.
#[derive(Clone, Debug)]
pub struct BodyDeviation {
    /// Body name.
    pub name: String,
    /// Largest distance between the engines' body positions, m.
    pub max_position_m: f64,
    /// Root-mean-square of that distance, m.
    pub rms_position_m: f64,
    /// Largest angle between the engines' body orientations, rad.
    pub max_rotation_rad: f64,
}

/// The result of [`compare_simulators`].
#[derive(Clone, Debug)]
pub struct CompareReport {
    /// The two backends, in the order of the CSV columns.
    pub backends: [String; 2],
    /// Name of the compared scene.
    pub scene_name: String,
    /// Control steps run.
    pub control_steps: usize,
    /// Simulated duration, s.
    pub seconds: f64,
    /// Per joint, in layout order (ball joints last).
    pub joints: Vec<JointDeviation>,
    /// Per body, in scene order.
    pub bodies: Vec<BodyDeviation>,
}

#[derive(Default, Clone)]
struct Deviation {
    max: f64,
    sum_sq: f64,
    count: usize,
}

impl Deviation {
    fn add(&mut self, value: f64) {
        self.max = self.max.max(value);
        self.sum_sq += value * value;
        self.count += 1;
    }
    fn rms(&self) -> f64 {
        (self.sum_sq / self.count.max(1) as f64).sqrt()
    }
}

/// Runs `sims`, two simulators built from `scene`, under the scripted open/close sweep and
/// measures how far they drift apart. With `series`, every joint and body value of every
/// control step is written there as long-format CSV (`time_s,kind,name,A,B,deviation`; ball
/// joints as `ball_rotation_rad` rows with the angle between the engines' rotations).
pub fn compare_simulators(
    scene: &Scene,
    mut sims: [Box<dyn Simulator>; 2],
    settings: &CompareSettings,
    mut series: Option<&mut dyn Write>,
) -> Result<CompareReport, CompareError> {
    settings.check()?;
    let backends = [sims[0].backend_name(), sims[1].backend_name()];
    let layout = sims[0].layout().clone();
    let period_s = scene.options.control_period_s();
    let steps = (settings.seconds / period_s).round().max(1.0) as usize;
    if let Some(f) = series.as_mut() {
        writeln!(
            f,
            "time_s,kind,name,{},{},deviation",
            backends[0], backends[1]
        )?;
    }
    let n_joints = layout.num_joints();
    let mut joint_dev = vec![Deviation::default(); n_joints];
    let mut body_pos_dev = vec![Deviation::default(); layout.body_names.len()];
    let mut body_rot_dev = vec![Deviation::default(); layout.body_names.len()];
    let (mut qa, mut qb) = (vec![0.0; n_joints], vec![0.0; n_joints]);
    let mut ball_dev = vec![Deviation::default(); layout.ball_joint_names.len()];
    let (mut balls_a, mut balls_b) = (Vec::new(), Vec::new());
    for step in 0..steps {
        let t = step as f64 * period_s;
        let targets = open_close_targets(&layout, t, settings.sweep_period_s, settings.closure);
        for sim in sims.iter_mut() {
            sim.set_actuator_targets(&targets)?;
            sim.step().map_err(|source| CompareError::Step {
                backend: sim.backend_name().to_string(),
                time_s: t,
                source,
            })?;
        }
        let t = t + period_s;
        sims[0].joint_positions(&mut qa);
        sims[1].joint_positions(&mut qb);
        for j in 0..n_joints {
            let d = (qa[j] - qb[j]).abs();
            joint_dev[j].add(d);
            if let Some(f) = series.as_mut() {
                // `joint_rad` for revolute joints, `joint_m` for prismatic ones.
                writeln!(
                    f,
                    "{t:.5},joint_{},{},{},{},{d}",
                    layout.joint_kinds[j].position_unit(),
                    layout.joint_names[j],
                    qa[j],
                    qb[j]
                )?;
            }
        }
        sims[0].ball_joints(&mut balls_a);
        sims[1].ball_joints(&mut balls_b);
        for (k, (a, b)) in balls_a.iter().zip(&balls_b).enumerate() {
            let d = rotation_distance_rad(a.rotation, b.rotation);
            ball_dev[k].add(d);
            if let Some(f) = series.as_mut() {
                writeln!(
                    f,
                    "{t:.5},ball_rotation_rad,{},,,{d}",
                    layout.ball_joint_names[k]
                )?;
            }
        }
        for b in 0..layout.body_names.len() {
            let (pa, pb) = (sims[0].body_pose(b), sims[1].body_pose(b));
            let dp = (pa.position_m - pb.position_m).length();
            let dr = rotation_distance_rad(pa.rotation, pb.rotation);
            body_pos_dev[b].add(dp);
            body_rot_dev[b].add(dr);
            if let Some(f) = series.as_mut() {
                writeln!(f, "{t:.5},body_position_m,{},,,{dp}", layout.body_names[b])?;
                writeln!(
                    f,
                    "{t:.5},body_rotation_rad,{},,,{dr}",
                    layout.body_names[b]
                )?;
            }
        }
    }
    if let Some(f) = series {
        f.flush()?;
    }
    let mut joints: Vec<JointDeviation> = joint_dev
        .iter()
        .enumerate()
        .map(|(j, d)| {
            let servo = scene
                .actuators
                .iter()
                .find(|a| a.joint == layout.joint_names[j]);
            JointDeviation {
                name: layout.joint_names[j].clone(),
                unit: layout.joint_kinds[j].position_unit(),
                max: d.max,
                rms: d.rms(),
                servo_kp: servo.map(|a| a.kp_nm_per_rad),
                servo_kd: servo.map(|a| a.kd_nm_s_per_rad),
            }
        })
        .collect();
    // Ball joints: the angle between the engines' rotations (passive, so no servo).
    joints.extend(ball_dev.iter().enumerate().map(|(k, d)| JointDeviation {
        name: layout.ball_joint_names[k].clone(),
        unit: "rad",
        max: d.max,
        rms: d.rms(),
        servo_kp: None,
        servo_kd: None,
    }));
    let bodies = (0..layout.body_names.len())
        .map(|b| BodyDeviation {
            name: layout.body_names[b].clone(),
            max_position_m: body_pos_dev[b].max,
            rms_position_m: body_pos_dev[b].rms(),
            max_rotation_rad: body_rot_dev[b].max,
        })
        .collect();
    Ok(CompareReport {
        backends: [backends[0].to_string(), backends[1].to_string()],
        scene_name: scene.name.clone(),
        control_steps: steps,
        seconds: settings.seconds,
        joints,
        bodies,
    })
}

impl fmt::Display for CompareReport {
    /// The CLI's table: per joint max and rms |Δq| with its servo gains, per body max and rms
    /// |Δp| (mm) and max Δθ.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "{} vs {} on `{}`: {} control steps ({:.2} s), scripted open/close sweep",
            self.backends[0], self.backends[1], self.scene_name, self.control_steps, self.seconds
        )?;
        let width = self
            .joints
            .iter()
            .map(|j| &j.name)
            .chain(self.bodies.iter().map(|b| &b.name))
            .map(|n| n.chars().count())
            .max()
            .unwrap_or(0)
            .max(16);
        writeln!(
            f,
            "{:<width$} {:>12} {:>12} {:>5} {:>11} {:>11}",
            "joint", "max |Δq|", "rms", "unit", "servo kp", "servo kd"
        )?;
        let gain = |g: Option<f64>| g.map_or("-".to_string(), |g| format!("{g:.4}"));
        for j in &self.joints {
            writeln!(
                f,
                "{:<width$} {:>12.5} {:>12.5} {:>5} {:>11} {:>11}",
                j.name,
                j.max,
                j.rms,
                j.unit,
                gain(j.servo_kp),
                gain(j.servo_kd)
            )?;
        }
        writeln!(
            f,
            "{:<width$} {:>12} {:>12} {:>12}",
            "body", "max |Δp| mm", "rms mm", "max Δθ rad"
        )?;
        for b in &self.bodies {
            writeln!(
                f,
                "{:<width$} {:>12.3} {:>12.3} {:>12.4}",
                b.name,
                b.max_position_m * 1e3,
                b.rms_position_m * 1e3,
                b.max_rotation_rad
            )?;
        }
        Ok(())
    }
}
