//! `<asset><hfield>`: height-field terrain for static geoms.
//!
//! `size = "rx ry elevation_z base_z"`, `nrow`, `ncol` and an inline `elevation` of
//! `nrow × ncol` values. As MuJoCo does, the elevation is normalized to [0, 1] and scaled by
//! `elevation_z`, and the attribute lists its rows from +y down (MuJoCo stores its first row at
//! +y, measured against MuJoCo 3.17); the scene keeps rows along +y ([`HeightField`]). The base
//! box below the surface (`base_z`) is not collided with. Elevation files (PNG or MuJoCo's
//! binary format) are refused with a message: write the values inline.

use std::sync::Arc;

use inhand_core::scene::{HeightField, MAX_HEIGHT_FIELD_SAMPLES};

use super::xml::{Attrs, IGNORED_EVERYWHERE};
use super::MjcfError;

/// Reads one `<hfield>` asset: its name and its heights.
pub(super) fn read_hfield_asset(a: &Attrs) -> Result<(String, Arc<HeightField>), MjcfError> {
    let name = a
        .str("name")
        .ok_or_else(|| a.invalid("name", "an hfield needs a name"))?
        .to_string();
    if a.str("file").is_some() {
        return Err(a.invalid(
            "file",
            "hfield elevation files are not read: give nrow, ncol and elevation inline",
        ));
    }
    let count = |key: &str| -> Result<usize, MjcfError> {
        match a.int(key)? {
            Some(n) if n >= 2 => Ok(n as usize),
            Some(n) => Err(a.invalid(key, format!("needs at least 2 samples, got {n}"))),
            None => Err(a.invalid(
                key,
                "an hfield needs nrow and ncol (elevation files are not read)",
            )),
        }
    };
    let (nrow, ncol) = (count("nrow")?, count("ncol")?);
    if nrow.saturating_mul(ncol) > MAX_HEIGHT_FIELD_SAMPLES {
        return Err(a.invalid(
            "nrow",
            format!("{nrow} × {ncol} samples is more than {MAX_HEIGHT_FIELD_SAMPLES}"),
        ));
    }
    let size = a
        .array::<4>("size")?
        .ok_or_else(|| a.invalid("size", "an hfield needs size=\"rx ry elevation_z base_z\""))?;
    if !size[..3].iter().all(|&v| v > 0.0) || size[3] < 0.0 {
        return Err(a.invalid(
            "size",
            format!(
                "rx, ry and elevation_z must be positive and base_z non-negative, got {size:?}"
            ),
        ));
    }
    let elevation = a
        .floats("elevation")?
        .unwrap_or_else(|| vec![0.0; nrow * ncol]);
    if elevation.len() != nrow * ncol {
        return Err(a.invalid(
            "elevation",
            format!("{} values for {nrow} × {ncol} samples", elevation.len()),
        ));
    }
    a.finish(&[IGNORED_EVERYWHERE, &["content_type"]].concat())?;
    let (lo, hi) = elevation
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &e| {
            (lo.min(e), hi.max(e))
        });
    let normalized = |e: f64| if hi > lo { (e - lo) / (hi - lo) } else { 0.0 };
    let heights_m = elevation
        .chunks(ncol)
        .rev()
        .flatten()
        .map(|&e| normalized(e) * size[2])
        .collect();
    let field = HeightField {
        nrow,
        ncol,
        heights_m,
        half_extents_m: [size[0], size[1]],
    };
    if let Some(problem) = field.problem() {
        return Err(a.invalid("elevation", problem));
    }
    Ok((name, Arc::new(field)))
}
