//! `<compiler>` settings and frames: `pos` plus one of `quat`, `axisangle`, `euler`, `xyaxes`,
//! `zaxis`, with angles in the compiler's unit and Euler angles in its `eulerseq`.

use std::path::PathBuf;

use glam::{DMat3, DQuat, DVec3};
use inhand_core::math::Pose;

use super::xml::{Attrs, Element};
use super::MjcfError;

/// What `<compiler>` elements say (MuJoCo's defaults where absent).
#[derive(Clone, Debug)]
pub(super) struct Compiler {
    /// `angle="degree"` (MuJoCo's default) or `"radian"`.
    pub degrees: bool,
    /// Three of `xyzXYZ`: lower case rotates about the moving axes, upper case about fixed ones.
    pub eulerseq: [u8; 3],
    /// `autolimits` (default true): a `range` alone makes a joint limited.
    pub autolimits: bool,
    /// `inertiafromgeom`: `Some(true)` always from geoms, `Some(false)` never, `None` auto.
    pub inertia_from_geom: Option<bool>,
    /// `meshdir`, else `assetdir`.
    pub mesh_dir: Option<PathBuf>,
    /// `boundmass`, kg, and `boundinertia`, kg·m²: lower bounds (0 = none).
    pub bound_mass_kg: f64,
    pub bound_inertia_kg_m2: f64,
}

impl Default for Compiler {
    fn default() -> Self {
        Self {
            degrees: true,
            eulerseq: *b"xyz",
            autolimits: true,
            inertia_from_geom: None,
            mesh_dir: None,
            bound_mass_kg: 0.0,
            bound_inertia_kg_m2: 0.0,
        }
    }
}

/// `<compiler>` attributes that change nothing the scene holds.
const COMPILER_IGNORED: &[&str] = &[
    "texturedir",
    "discardvisual",
    "convexhull",
    "usethread",
    "fusestatic",
    "inertiagrouprange",
    "exactmeshinertia",
    "balanceinertia",
    "strippath",
    "settotalmass",
    "fitaabb",
    "saveinertial",
    "alignfree",
];

impl Compiler {
    /// Applies one `<compiler>` element over the current settings.
    pub fn apply(&mut self, el: &Element) -> Result<(), MjcfError> {
        let a = Attrs::new(el, None);
        if let Some(angle) = a.keyword("angle", &["degree", "radian"])? {
            self.degrees = angle == "degree";
        }
        if let Some(seq) = a.str("eulerseq") {
            let bytes = seq.trim().as_bytes();
            let ok = bytes.len() == 3 && bytes.iter().all(|c| b"xyzXYZ".contains(c));
            match (ok, <[u8; 3]>::try_from(bytes)) {
                (true, Ok(s)) => self.eulerseq = s,
                _ => return Err(a.invalid("eulerseq", "expected three of x, y, z, X, Y, Z")),
            }
        }
        if let Some(c) = a.keyword("coordinate", &["local", "global"])? {
            if c == "global" {
                return Err(a.invalid("coordinate", "only local coordinates are supported"));
            }
        }
        if let Some(v) = a.tristate("autolimits")? {
            self.autolimits = v;
        }
        if let Some(v) = a.keyword("inertiafromgeom", &["true", "false", "auto"])? {
            self.inertia_from_geom = match v.as_str() {
                "true" => Some(true),
                "false" => Some(false),
                _ => None,
            };
        }
        let asset_dir = a.str("assetdir").map(PathBuf::from);
        if let Some(dir) = a.str("meshdir").map(PathBuf::from).or(asset_dir) {
            self.mesh_dir = Some(dir);
        }
        self.bound_mass_kg = a.non_negative("boundmass", self.bound_mass_kg)?;
        self.bound_inertia_kg_m2 = a.non_negative("boundinertia", self.bound_inertia_kg_m2)?;
        a.finish(COMPILER_IGNORED)
    }

    /// An angle as written, in rad.
    pub fn angle_rad(&self, value: f64) -> f64 {
        if self.degrees {
            value.to_radians()
        } else {
            value
        }
    }

    /// The frame of an element: `pos` and at most one orientation attribute.
    pub fn pose(&self, a: &Attrs) -> Result<Pose, MjcfError> {
        let pos = a.array::<3>("pos")?.map_or(DVec3::ZERO, DVec3::from_array);
        Ok(Pose::new(pos, self.rotation(a)?))
    }

    /// The orientation attribute of an element (identity when none).
    pub fn rotation(&self, a: &Attrs) -> Result<DQuat, MjcfError> {
        let given: Vec<&str> = ["quat", "axisangle", "euler", "xyaxes", "zaxis"]
            .into_iter()
            .filter(|k| a.str(k).is_some())
            .collect();
        let Some(&key) = given.first() else {
            return Ok(DQuat::IDENTITY);
        };
        if given.len() > 1 {
            return Err(a.invalid(
                given[1],
                format!("orientation given twice (`{key}` and `{}`)", given[1]),
            ));
        }
        let q = match key {
            "quat" => {
                let [w, x, y, z] = a.array::<4>(key)?.unwrap_or([1.0, 0.0, 0.0, 0.0]);
                DQuat::from_xyzw(x, y, z, w)
            }
            "axisangle" => {
                let [x, y, z, angle] = a.array::<4>(key)?.unwrap_or_default();
                let axis = unit(a, key, DVec3::new(x, y, z))?;
                DQuat::from_axis_angle(axis, self.angle_rad(angle))
            }
            "euler" => {
                let angles = a.array::<3>(key)?.unwrap_or_default();
                let mut q = DQuat::IDENTITY;
                for (c, angle) in self.eulerseq.iter().zip(angles) {
                    let axis = match c.to_ascii_lowercase() {
                        b'x' => DVec3::X,
                        b'y' => DVec3::Y,
                        _ => DVec3::Z,
                    };
                    let r = DQuat::from_axis_angle(axis, self.angle_rad(angle));
                    // Moving axes compose on the right, fixed ones on the left.
                    q = if c.is_ascii_lowercase() { q * r } else { r * q };
                }
                q
            }
            "xyaxes" => {
                let v = a.array::<6>(key)?.unwrap_or_default();
                let x = unit(a, key, DVec3::new(v[0], v[1], v[2]))?;
                let y = DVec3::new(v[3], v[4], v[5]);
                let y = unit(a, key, y - x * x.dot(y))?;
                DQuat::from_mat3(&DMat3::from_cols(x, y, x.cross(y)))
            }
            _ => {
                let z = unit(
                    a,
                    key,
                    a.array::<3>(key)?.map_or(DVec3::Z, DVec3::from_array),
                )?;
                DQuat::from_rotation_arc(DVec3::Z, z)
            }
        };
        let n = q.length();
        if !(n.is_finite() && n > 1e-9) {
            return Err(a.invalid(key, "orientation of zero length"));
        }
        Ok(q / n)
    }
}

/// A direction normalized, or an error naming the attribute.
pub(super) fn unit(a: &Attrs, key: &str, v: DVec3) -> Result<DVec3, MjcfError> {
    let n = v.length();
    if n.is_finite() && n > 1e-12 {
        Ok(v / n)
    } else {
        Err(a.invalid(key, "direction of zero length"))
    }
}
