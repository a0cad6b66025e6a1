//! The bank of stable initial states for the palm-down in-air task (paper §4.2.2: "about 250
//! ending states for each object … from the successful lifting episodes"; velocities are zero).
//!
//! # File format (JSON, version 1)
//!
//! ```json
//! {
//!   "format": "inhand-state-bank",
//!   "version": 1,
//!   "joint_names": ["WRJ1", "WRJ0", "..."],
//!   "objects": {
//!     "<object name>": [
//!       { "joint_positions_rad": [24 numbers, in joint_names order],
//!         "object_position_m": [x, y, z],
//!         "object_orientation_wxyz": [w, x, y, z],
//!         "actuator_targets_rad": [20 numbers, optional] }
//!     ]
//!   }
//! }
//! ```
//!
//! The object position is the object body frame's origin in the world frame (hand base at the
//! origin, palm down). Files are written atomically (temporary file in the same folder, then
//! rename), so a crash never leaves a half-written bank.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use glam::{DQuat, DVec3};
use inhand_core::math::{quat_from_wxyz, quat_to_wxyz, Pose};
use rand::Rng;
use serde::{Deserialize, Serialize};

use inhand_core::layout::ModelLayout;

use crate::error::TaskError;

/// Identifies bank files.
pub const BANK_FORMAT: &str = "inhand-state-bank";
/// Current file-format version.
pub const BANK_VERSION: u32 = 1;
/// How far a stored joint position may lie outside the joint's range, rad (a resting grasp
/// presses joints slightly past their limits on both engines).
pub const JOINT_RANGE_MARGIN_RAD: f64 = 0.05;
/// Farthest a stored object may be from the hand base, m (the hand is about 0.45 m long).
pub const MAX_OBJECT_DISTANCE_M: f64 = 0.5;
/// How far the norm of a stored orientation may be from 1 (JSON keeps 17 digits).
pub const UNIT_QUATERNION_TOLERANCE: f64 = 1e-6;
/// Largest magnitude of a stored joint position or actuator target, rad.
pub const MAX_JOINT_POSITION_RAD: f64 = 10.0;
/// States kept per object by default (paper: about 250).
pub const DEFAULT_STATES_PER_OBJECT: usize = 250;

/// One stable configuration: hand joints and object pose, velocities zero.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BankState {
    /// Hand joint positions, rad, in the bank's `joint_names` order.
    pub joint_positions_rad: Vec<f64>,
    /// World position of the object body frame, m.
    pub object_position_m: [f64; 3],
    /// World orientation of the object, quaternion `[w, x, y, z]`.
    pub object_orientation_wxyz: [f64; 4],
    /// Optional actuator targets that held the grasp (our addition to the paper's state).
    /// When present, a reset starts from them, so the hand keeps squeezing; without them the
    /// targets start at the joint positions and the grip is slack until the policy acts.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub actuator_targets_rad: Option<Vec<f64>>,
}

impl BankState {
    /// A state from joint positions (rad) and the object's world pose, without actuator targets.
    pub fn new(joint_positions_rad: Vec<f64>, object_pose: Pose) -> Self {
        Self {
            joint_positions_rad,
            object_position_m: object_pose.position_m.to_array(),
            object_orientation_wxyz: quat_to_wxyz(object_pose.rotation),
            actuator_targets_rad: None,
        }
    }

    /// Adds the actuator targets that held this state.
    pub fn with_targets(mut self, actuator_targets_rad: Vec<f64>) -> Self {
        self.actuator_targets_rad = Some(actuator_targets_rad);
        self
    }

    /// The object body pose (orientation normalized).
    pub fn object_pose(&self) -> Pose {
        Pose::new(
            DVec3::from_array(self.object_position_m),
            quat_from_wxyz(self.object_orientation_wxyz),
        )
    }

    fn is_finite(&self) -> bool {
        self.joint_positions_rad.iter().all(|v| v.is_finite())
            && self
                .actuator_targets_rad
                .iter()
                .flatten()
                .all(|v| v.is_finite())
            && self.object_position_m.iter().all(|v| v.is_finite())
            && self.object_orientation_wxyz.iter().all(|v| v.is_finite())
            && DQuat::from_array([
                self.object_orientation_wxyz[1],
                self.object_orientation_wxyz[2],
                self.object_orientation_wxyz[3],
                self.object_orientation_wxyz[0],
            ])
            .length()
                > 1e-6
    }
}

#[derive(Serialize, Deserialize)]
struct BankFile {
    format: String,
    version: u32,
    joint_names: Vec<String>,
    #[serde(deserialize_with = "unique_keys")]
    objects: BTreeMap<String, Vec<BankState>>,
}

/// Reads a JSON object whose keys must be unique (serde would keep the last of a repeated key
/// and silently drop the states before it).
fn unique_keys<'de, D>(deserializer: D) -> Result<BTreeMap<String, Vec<BankState>>, D::Error>
where
    D: serde::Deserializer<'de>,
{
    struct Visitor;
    impl<'de> serde::de::Visitor<'de> for Visitor {
        type Value = BTreeMap<String, Vec<BankState>>;
        fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
            f.write_str("a map from object names to lists of states")
        }
        fn visit_map<A: serde::de::MapAccess<'de>>(
            self,
            mut map: A,
        ) -> Result<Self::Value, A::Error> {
            let mut out = BTreeMap::new();
            while let Some((key, states)) = map.next_entry::<String, Vec<BankState>>()? {
                if out.contains_key(&key) {
                    return Err(serde::de::Error::custom(format!(
                        "object `{key}` appears twice"
                    )));
                }
                out.insert(key, states);
            }
            Ok(out)
        }
    }
    deserializer.deserialize_map(Visitor)
}

/// Initial states per object name.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct StateBank {
    joint_names: Vec<String>,
    objects: BTreeMap<String, Vec<BankState>>,
}

impl StateBank {
    /// An empty bank for a hand with these joints (canonical order).
    pub fn new(joint_names: Vec<String>) -> Self {
        Self {
            joint_names,
            objects: BTreeMap::new(),
        }
    }

    /// Joint names the states' `joint_positions_rad` follow.
    pub fn joint_names(&self) -> &[String] {
        &self.joint_names
    }

    /// Adds a state; returns an error if it does not fit the joint list or is not finite.
    pub fn push(&mut self, object: &str, state: BankState) -> Result<(), TaskError> {
        if state.joint_positions_rad.len() != self.joint_names.len() {
            return Err(TaskError::BankMismatch {
                object: object.to_string(),
                reason: format!(
                    "{} joint positions, the bank's hand has {} joints",
                    state.joint_positions_rad.len(),
                    self.joint_names.len()
                ),
            });
        }
        if !state.is_finite() {
            return Err(TaskError::BankMismatch {
                object: object.to_string(),
                reason: "non-finite or degenerate state".into(),
            });
        }
        let norm = DQuat::from_array(state.object_orientation_wxyz).length();
        if (norm - 1.0).abs() > UNIT_QUATERNION_TOLERANCE {
            return Err(TaskError::BankMismatch {
                object: object.to_string(),
                reason: format!(
                    "object_orientation_wxyz {:?} has norm {norm}, not 1 (a rotation is a unit quaternion)",
                    state.object_orientation_wxyz
                ),
            });
        }
        if let Some((i, q)) = state
            .joint_positions_rad
            .iter()
            .chain(state.actuator_targets_rad.iter().flatten())
            .enumerate()
            .find(|(_, q)| q.abs() > MAX_JOINT_POSITION_RAD)
        {
            return Err(TaskError::BankMismatch {
                object: object.to_string(),
                reason: format!(
                    "joint value {i} is {q} rad (a hand joint stays within ±{MAX_JOINT_POSITION_RAD} rad)"
                ),
            });
        }
        let distance_m = DVec3::from_array(state.object_position_m).length();
        if distance_m > MAX_OBJECT_DISTANCE_M {
            return Err(TaskError::BankMismatch {
                object: object.to_string(),
                reason: format!(
                    "the object is {distance_m:.3} m from the hand base (at most {MAX_OBJECT_DISTANCE_M} m)"
                ),
            });
        }
        self.objects
            .entry(object.to_string())
            .or_default()
            .push(state);
        Ok(())
    }

    /// Like [`push`](Self::push) but keeps at most `capacity` states per object (returns
    /// whether the state was stored).
    pub fn push_capped(
        &mut self,
        object: &str,
        state: BankState,
        capacity: usize,
    ) -> Result<bool, TaskError> {
        if self.states(object).len() >= capacity {
            return Ok(false);
        }
        self.push(object, state).map(|()| true)
    }

    /// The states stored for an object (empty if none).
    pub fn states(&self, object: &str) -> &[BankState] {
        self.objects.get(object).map_or(&[], Vec::as_slice)
    }

    /// A uniformly drawn state of an object.
    pub fn sample<R: Rng + ?Sized>(&self, object: &str, rng: &mut R) -> Option<&BankState> {
        let states = self.states(object);
        if states.is_empty() {
            None
        } else {
            Some(&states[rng.gen_range(0..states.len())])
        }
    }

    /// Object names with at least one state.
    pub fn objects(&self) -> impl Iterator<Item = (&str, usize)> {
        self.objects.iter().map(|(k, v)| (k.as_str(), v.len()))
    }

    /// States over all objects.
    pub fn total_states(&self) -> usize {
        self.objects.values().map(Vec::len).sum()
    }

    /// Writes the bank atomically.
    pub fn save(&self, path: &Path) -> Result<(), TaskError> {
        let file = BankFile {
            format: BANK_FORMAT.to_string(),
            version: BANK_VERSION,
            joint_names: self.joint_names.clone(),
            objects: self.objects.clone(),
        };
        let text = serde_json::to_vec(&file).map_err(|e| TaskError::BankFile {
            path: path.to_path_buf(),
            reason: e.to_string(),
        })?;
        write_atomically(path, &text)
    }

    /// Reads a bank written by [`save`](Self::save).
    pub fn load(path: &Path) -> Result<Self, TaskError> {
        let bytes = std::fs::read(path).map_err(|source| TaskError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_json(&bytes, path)
    }

    /// [`load`](Self::load) on the bytes of a bank file already read; `path` names it in errors.
    pub fn from_json(bytes: &[u8], path: &Path) -> Result<Self, TaskError> {
        let bad = |reason: String| TaskError::BankFile {
            path: path.to_path_buf(),
            reason,
        };
        let file: BankFile = serde_json::from_slice(bytes).map_err(|e| bad(e.to_string()))?;
        if file.format != BANK_FORMAT {
            return Err(bad(format!(
                "format `{}`, expected `{BANK_FORMAT}`",
                file.format
            )));
        }
        if file.version != BANK_VERSION {
            return Err(bad(format!(
                "version {}, this build reads version {BANK_VERSION}",
                file.version
            )));
        }
        let mut bank = StateBank::new(file.joint_names);
        for (object, states) in file.objects {
            for s in states {
                bank.push(&object, s).map_err(|e| bad(e.to_string()))?;
            }
        }
        Ok(bank)
    }

    /// Checks the bank against the scene it will reset: the same joints in the same order,
    /// every joint position within its range (± [`JOINT_RANGE_MARGIN_RAD`]), and actuator
    /// targets, where given, one per actuator. The first offending state is named.
    pub fn check_scene(&self, layout: &ModelLayout) -> Result<(), TaskError> {
        self.check_hand(
            &layout.joint_names,
            &layout.joint_ranges_rad,
            layout.actuator_joints.len(),
        )
    }

    /// [`check_scene`](Self::check_scene) from the hand's joint names, ranges and actuator count.
    pub fn check_hand(
        &self,
        joint_names: &[String],
        joint_ranges_rad: &[[f64; 2]],
        num_actuators: usize,
    ) -> Result<(), TaskError> {
        if self.joint_names != joint_names {
            return Err(TaskError::BankMismatch {
                object: String::from("*"),
                reason: format!(
                    "bank joints {:?} differ from the scene's {:?}",
                    self.joint_names, joint_names
                ),
            });
        }
        for (object, states) in &self.objects {
            for (k, state) in states.iter().enumerate() {
                let bad = |reason: String| TaskError::BankMismatch {
                    object: object.clone(),
                    reason: format!("state {k}: {reason}"),
                };
                for ((name, &q), range) in joint_names
                    .iter()
                    .zip(&state.joint_positions_rad)
                    .zip(joint_ranges_rad)
                {
                    if q < range[0] - JOINT_RANGE_MARGIN_RAD
                        || q > range[1] + JOINT_RANGE_MARGIN_RAD
                    {
                        return Err(bad(format!(
                            "joint `{name}` at {q} rad is outside its range [{}, {}] rad",
                            range[0], range[1]
                        )));
                    }
                }
                if let Some(targets) = &state.actuator_targets_rad {
                    if targets.len() != num_actuators {
                        return Err(bad(format!(
                            "{} actuator targets, the hand has {num_actuators} actuators",
                            targets.len(),
                        )));
                    }
                }
            }
        }
        Ok(())
    }
}

/// Writes `bytes` to `path` atomically ([`inhand_core::atomic_file`]), creating its folder.
pub fn write_atomically(path: &Path, bytes: &[u8]) -> Result<(), TaskError> {
    let io = |p: &Path| {
        let p: PathBuf = p.to_path_buf();
        move |source| TaskError::Io { path: p, source }
    };
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir).map_err(io(dir))?;
    inhand_core::atomic_file::write(path, bytes).map_err(io(path))
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    fn names() -> Vec<String> {
        (0..3).map(|i| format!("J{i}")).collect()
    }

    fn state(x: f64) -> BankState {
        BankState::new(
            vec![x, -x, 0.5],
            Pose::new(DVec3::new(x, 0.0, -0.05), DQuat::from_rotation_z(x)),
        )
    }

    #[test]
    fn save_load_round_trip_and_no_temp_left() {
        let dir = std::env::temp_dir().join(format!("inhand_bank_test_{}", std::process::id()));
        let path = dir.join("bank.json");
        let mut bank = StateBank::new(names());
        for i in 0..5 {
            bank.push("cube", state(i as f64 * 0.1)).unwrap();
        }
        bank.push("sphere", state(0.45).with_targets(vec![0.1; 20]))
            .unwrap();
        bank.save(&path).unwrap();
        let back = StateBank::load(&path).unwrap();
        assert_eq!(back, bank);
        assert_eq!(back.states("cube").len(), 5);
        assert_eq!(back.total_states(), 6);
        let leftovers: Vec<_> = std::fs::read_dir(&dir)
            .unwrap()
            .filter_map(|e| e.ok())
            .filter(|e| e.file_name().to_string_lossy().contains(".tmp."))
            .collect();
        assert!(leftovers.is_empty());
        let pose = back.states("cube")[3].object_pose();
        assert!((pose.position_m.x - 0.3).abs() < 1e-12);
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn bad_files_and_states_are_typed_errors() {
        let dir = std::env::temp_dir().join(format!("inhand_bank_bad_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("bad.json");
        std::fs::write(&path, b"{\"format\": \"something-else\", \"version\": 1, \"joint_names\": [], \"objects\": {}}").unwrap();
        assert!(matches!(
            StateBank::load(&path),
            Err(TaskError::BankFile { .. })
        ));
        std::fs::write(&path, b"not json").unwrap();
        assert!(matches!(
            StateBank::load(&path),
            Err(TaskError::BankFile { .. })
        ));
        assert!(matches!(
            StateBank::load(&dir.join("missing.json")),
            Err(TaskError::Io { .. })
        ));
        let mut bank = StateBank::new(names());
        let mut s = state(0.1);
        s.joint_positions_rad.push(1.0);
        assert!(bank.push("cube", s).is_err());
        let mut s = state(0.1);
        s.object_position_m[0] = f64::NAN;
        assert!(bank.push("cube", s).is_err());
        let mut s = state(0.1);
        s.object_position_m = [100.0, 0.0, 0.0];
        let err = bank.push("cube", s).unwrap_err().to_string();
        assert!(err.contains("100.000 m from the hand base"), "{err}");
        let ranges = vec![[-1.0, 1.0]; 3];
        let check = |b: &StateBank| b.check_hand(&names(), &ranges, 2);
        bank.push("cube", state(0.1)).unwrap();
        assert!(check(&bank).is_ok());
        assert!(bank.check_hand(&names()[..2], &ranges, 2).is_err());
        let mut far = bank.clone();
        let mut s = state(0.1);
        s.joint_positions_rad[1] = 5.0;
        far.push("mug", s).unwrap();
        let err = check(&far).unwrap_err().to_string();
        assert!(err.contains("`J1` at 5 rad is outside its range"), "{err}");
        // Absurd joint values and targets, and non-unit orientations, never enter a bank.
        let mut s = state(0.1);
        s.joint_positions_rad[1] = 1000.0;
        let err = bank.push("mug", s).unwrap_err().to_string();
        assert!(err.contains("joint value 1 is 1000 rad"), "{err}");
        let err = bank
            .push("mug", state(0.1).with_targets(vec![0.0, -50.0]))
            .unwrap_err()
            .to_string();
        assert!(err.contains("joint value 4 is -50 rad"), "{err}");
        let mut s = state(0.1);
        s.object_orientation_wxyz = [2.0, 0.0, 0.0, 0.0];
        let err = bank.push("mug", s).unwrap_err().to_string();
        assert!(err.contains("has norm 2, not 1"), "{err}");
        let mut wrong_targets = bank.clone();
        wrong_targets
            .push("mug", state(0.2).with_targets(vec![0.0; 5]))
            .unwrap();
        let err = check(&wrong_targets).unwrap_err().to_string();
        assert!(err.contains("5 actuator targets, the hand has 2"), "{err}");
        let one = r#"{"joint_positions_rad": [0, 0, 0], "object_position_m": [0, 0, -0.05], "object_orientation_wxyz": [1, 0, 0, 0]}"#;
        std::fs::write(
            &path,
            format!(
                r#"{{"format": "{BANK_FORMAT}", "version": 1, "joint_names": ["J0", "J1", "J2"], "objects": {{"cube": [{one}], "cube": [{one}]}}}}"#
            ),
        )
        .unwrap();
        let err = StateBank::load(&path).unwrap_err().to_string();
        assert!(err.contains("object `cube` appears twice"), "{err}");
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn capped_push_and_sampling() {
        let mut bank = StateBank::new(names());
        for i in 0..10 {
            bank.push_capped("cube", state(i as f64 * 0.01), 4).unwrap();
        }
        assert_eq!(bank.states("cube").len(), 4);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
        assert!(bank.sample("cube", &mut rng).is_some());
        assert!(bank.sample("mug", &mut rng).is_none());
    }
}
