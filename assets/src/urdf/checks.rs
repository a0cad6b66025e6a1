//! Checks of the values a URDF gives its joints: limits, non-negative dynamics, mimic chains.

use std::collections::HashMap;

use super::UrdfError;

/// A joint limit at least this large in magnitude means "unlimited" (rad or m).
pub const UNLIMITED_LIMIT: f64 = 1e10;

/// The position range of a revolute (rad) or prismatic (m) joint; `None` for continuous
/// joints and the other types.
///
/// urdf-rs reads a missing `<limit>` as all zeros (URDF 1.0/1.1) or as ±infinity (URDF 1.2);
/// both are errors here, as are `lower >= upper` and NaN. A limit of magnitude
/// [`UNLIMITED_LIMIT`] or more reads as unlimited (`None`), with a warning.
pub(super) fn limits_of(j: &urdf_rs::Joint) -> Result<Option<[f64; 2]>, UrdfError> {
    let kind = match j.joint_type {
        urdf_rs::JointType::Revolute => "revolute",
        urdf_rs::JointType::Prismatic => "prismatic",
        _ => return Ok(None),
    };
    let l = &j.limit;
    let (lo, hi) = (l.lower, l.upper);
    let missing = lo == 0.0 && hi == 0.0 && l.effort == 0.0 && l.velocity == 0.0;
    if lo.is_finite() && hi.is_finite() && lo.abs().max(hi.abs()) >= UNLIMITED_LIMIT {
        // The URDF ecosystem's way to write "no limit" (±1e16, ±1e30 from exporters).
        log::warn!(
            "joint `{}` ({kind}): limit lower = {lo}, upper = {hi} is read as unlimited (|limit| ≥ {UNLIMITED_LIMIT:e})",
            j.name
        );
        return Ok(None);
    }
    let problem = if missing {
        "no `<limit>` element (or an all-zero one)".to_string()
    } else if !(lo.is_finite() && hi.is_finite()) {
        format!("non-finite limit lower = {lo}, upper = {hi}")
    } else if lo > hi {
        format!("lower limit {lo} is above upper limit {hi}")
    } else if lo == hi {
        format!("empty range: lower = upper = {lo}")
    } else {
        return Ok(Some([lo, hi]));
    };
    Err(UrdfError::JointLimit {
        joint: j.name.clone(),
        kind,
        problem,
    })
}

/// Errors on a `<mimic>` cycle (`a` follows `b` follows … follows `a`), naming its joints.
pub(super) fn check_mimic_cycles(joints: &[urdf_rs::Joint]) -> Result<(), UrdfError> {
    let leader_of: HashMap<&str, &str> = joints
        .iter()
        .filter_map(|j| {
            j.mimic
                .as_ref()
                .map(|m| (j.name.as_str(), m.joint.as_str()))
        })
        .collect();
    let mut done: std::collections::HashSet<&str> = Default::default();
    for j in joints {
        let mut path: Vec<&str> = Vec::new();
        let mut at = j.name.as_str();
        while !done.contains(at) {
            if let Some(start) = path.iter().position(|&p| p == at) {
                let mut cycle: Vec<String> = path[start..].iter().map(|s| s.to_string()).collect();
                cycle.push(at.to_string());
                return Err(UrdfError::MimicCycle { joints: cycle });
            }
            path.push(at);
            match leader_of.get(at) {
                Some(&leader) => at = leader,
                None => break,
            }
        }
        done.extend(path);
    }
    Ok(())
}

/// A joint value that must be a non-negative number (`+inf` allowed when `allow_inf`).
pub(super) fn non_negative(
    j: &urdf_rs::Joint,
    what: &'static str,
    value: f64,
    allow_inf: bool,
) -> Result<f64, UrdfError> {
    let ok = value >= 0.0 && (value.is_finite() || allow_inf);
    if ok {
        Ok(value)
    } else {
        Err(UrdfError::InvalidJointValue {
            joint: j.name.clone(),
            what,
            value,
            requirement: if allow_inf {
                "must be ≥ 0"
            } else {
                "must be finite and ≥ 0"
            },
        })
    }
}

/// Deepest element nesting URDF text may have. A URDF is about six levels deep
/// (`robot/link/collision/geometry/mesh`); the XML readers behind urdf-rs recurse once per
/// level, so thousands of nested elements overflow the stack and abort the process (found
/// by `inhand-fuzz`: 100 000 nested elements killed the importer).
pub const MAX_XML_DEPTH: usize = 256;

/// The element nesting depth of XML text, or the first depth above `max` (an estimate that
/// never undercounts: comments, CDATA, processing instructions, declarations and quoted
/// attribute values are skipped, every other `<name` opens and `</` or `/>` closes).
pub(super) fn xml_depth_exceeds(text: &str, max: usize) -> Option<usize> {
    let b = text.as_bytes();
    let skip_to = |from: usize, end: &[u8]| -> usize {
        b[from..]
            .windows(end.len())
            .position(|w| w == end)
            .map_or(b.len(), |p| from + p + end.len())
    };
    let (mut i, mut depth) = (0usize, 0usize);
    while i < b.len() {
        if b[i] != b'<' {
            i += 1;
            continue;
        }
        let rest = &b[i..];
        if rest.starts_with(b"<!--") {
            i = skip_to(i + 4, b"-->");
        } else if rest.starts_with(b"<![CDATA[") {
            i = skip_to(i + 9, b"]]>");
        } else if rest.starts_with(b"<?") {
            i = skip_to(i + 2, b"?>");
        } else if rest.starts_with(b"<!") {
            i = skip_to(i + 2, b">");
        } else if rest.starts_with(b"</") {
            depth = depth.saturating_sub(1);
            i = skip_to(i + 2, b">");
        } else {
            // An opening tag: find its end outside quoted attribute values.
            let mut j = i + 1;
            let mut quote = None;
            while j < b.len() {
                match (quote, b[j]) {
                    (Some(q), c) if c == q => quote = None,
                    (Some(_), _) => {}
                    (None, c @ (b'"' | b'\'')) => quote = Some(c),
                    (None, b'>') => break,
                    _ => {}
                }
                j += 1;
            }
            let self_closing = j > i + 1 && b[j - 1] == b'/';
            if !self_closing {
                depth += 1;
                if depth > max {
                    return Some(depth);
                }
            }
            i = j + 1;
        }
    }
    None
}
