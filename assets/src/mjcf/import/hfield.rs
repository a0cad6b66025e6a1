//! `<asset><hfield>`: height-field terrain for static geoms.
//!
//! `size = "rx ry elevation_z base_z"` and the elevation, either inline (`nrow`, `ncol` and
//! `nrow × ncol` values in `elevation`) or from a `file` found as MuJoCo finds it (under
//! `meshdir`, else `assetdir`, else the model's directory). As MuJoCo does, the elevation is
//! normalized to [0, 1] and scaled by `elevation_z`. Row order, measured against MuJoCo 3.17:
//! - the inline attribute and a PNG list their rows from +y down (MuJoCo stores the first row
//!   last, at +y);
//! - MuJoCo's binary format (little-endian `i32 nrow`, `i32 ncol`, then `nrow × ncol` `f32`)
//!   lists them from −y up, as stored.
//!
//! A PNG's elevation is its 8-bit red channel (its grey level in a grey image): MuJoCo's PNG
//! reader takes the red channel of a colour image. The scene keeps rows along +y
//! ([`HeightField`]). The base box below the surface (`base_z`) is not collided with.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use inhand_core::scene::{HeightField, MAX_HEIGHT_FIELD_SAMPLES};

use super::xml::{Attrs, IGNORED_EVERYWHERE};
use super::MjcfError;

/// An elevation grid with its rows from −y up, before normalization.
struct Elevation {
    nrow: usize,
    ncol: usize,
    rows_from_minus_y: Vec<f64>,
}

/// Reads one `<hfield>` asset: its name and its heights. A `file` is looked up in `dir` (the
/// mesh directory) when it is relative.
pub(super) fn read_hfield_asset(
    a: &Attrs,
    dir: Option<&Path>,
) -> Result<(String, Arc<HeightField>), MjcfError> {
    let name = a
        .str("name")
        .ok_or_else(|| a.invalid("name", "an hfield needs a name"))?
        .to_string();
    let elevation = match a.str("file") {
        Some(file) => {
            for key in ["nrow", "ncol", "elevation"] {
                if a.int(key).ok().flatten().is_some_and(|n| n != 0)
                    || (key == "elevation" && a.str(key).is_some())
                {
                    return Err(a.invalid(key, "give an elevation file or the values, not both"));
                }
            }
            let path = dir.map_or_else(|| PathBuf::from(file), |d| d.join(file));
            read_elevation_file(&path).map_err(|reason| a.invalid("file", reason))?
        }
        None => read_inline(a)?,
    };
    let Elevation {
        nrow,
        ncol,
        rows_from_minus_y,
    } = elevation;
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
    a.finish(&[IGNORED_EVERYWHERE, &["content_type"]].concat())?;
    let (lo, hi) = rows_from_minus_y
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &e| {
            (lo.min(e), hi.max(e))
        });
    let normalized = |e: f64| if hi > lo { (e - lo) / (hi - lo) } else { 0.0 };
    let field = HeightField {
        nrow,
        ncol,
        heights_m: rows_from_minus_y
            .iter()
            .map(|&e| normalized(e) * size[2])
            .collect(),
        half_extents_m: [size[0], size[1]],
    };
    if let Some(problem) = field.problem() {
        return Err(a.invalid("elevation", problem));
    }
    Ok((name, Arc::new(field)))
}

/// `nrow`, `ncol` and `elevation` written in the element.
fn read_inline(a: &Attrs) -> Result<Elevation, MjcfError> {
    let count = |key: &str| -> Result<usize, MjcfError> {
        match a.int(key)? {
            Some(n) if n >= 2 => Ok(n as usize),
            Some(n) => Err(a.invalid(key, format!("needs at least 2 samples, got {n}"))),
            None => Err(a.invalid(key, "an hfield needs nrow and ncol, or an elevation file")),
        }
    };
    let (nrow, ncol) = (count("nrow")?, count("ncol")?);
    if nrow.saturating_mul(ncol) > MAX_HEIGHT_FIELD_SAMPLES {
        return Err(a.invalid(
            "nrow",
            format!("{nrow} × {ncol} samples is more than {MAX_HEIGHT_FIELD_SAMPLES}"),
        ));
    }
    let values = a
        .floats("elevation")?
        .unwrap_or_else(|| vec![0.0; nrow * ncol]);
    if values.len() != nrow * ncol {
        return Err(a.invalid(
            "elevation",
            format!("{} values for {nrow} × {ncol} samples", values.len()),
        ));
    }
    Ok(Elevation {
        nrow,
        ncol,
        rows_from_minus_y: values.chunks(ncol).rev().flatten().copied().collect(),
    })
}

/// A PNG (by its extension, as MuJoCo decides) or MuJoCo's binary elevation file.
fn read_elevation_file(path: &Path) -> Result<Elevation, String> {
    let bytes = std::fs::read(path).map_err(|e| format!("cannot read {}: {e}", path.display()))?;
    let is_png = path
        .extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("png"));
    let (nrow, ncol, rows_from_minus_y) = if is_png {
        let image = image::load_from_memory_with_format(&bytes, image::ImageFormat::Png)
            .map_err(|e| format!("{}: not a readable PNG: {e}", path.display()))?
            .to_rgb8();
        let (ncol, nrow) = (image.width() as usize, image.height() as usize);
        let red: Vec<f64> = image.pixels().map(|p| f64::from(p.0[0])).collect();
        let rows = red.chunks(ncol.max(1)).rev().flatten().copied().collect();
        (nrow, ncol, rows)
    } else {
        let header = |at: usize| -> Result<usize, String> {
            let word: [u8; 4] = bytes
                .get(at..at + 4)
                .and_then(|b| b.try_into().ok())
                .ok_or_else(|| format!("{}: shorter than its 8-byte header", path.display()))?;
            usize::try_from(i32::from_le_bytes(word))
                .map_err(|_| format!("{}: negative row or column count", path.display()))
        };
        let (nrow, ncol) = (header(0)?, header(4)?);
        let expected = nrow
            .checked_mul(ncol)
            .and_then(|n| n.checked_mul(4))
            .and_then(|n| n.checked_add(8));
        if expected != Some(bytes.len()) {
            return Err(format!(
                "{}: {} bytes, but a {nrow} × {ncol} binary elevation file holds 8 + 4 × {nrow} \
                 × {ncol}",
                path.display(),
                bytes.len()
            ));
        }
        let values = bytes[8..]
            .chunks_exact(4)
            .map(|w| f64::from(f32::from_le_bytes([w[0], w[1], w[2], w[3]])))
            .collect::<Vec<_>>();
        if values.iter().any(|v| !v.is_finite()) {
            return Err(format!(
                "{}: elevation values must be finite",
                path.display()
            ));
        }
        (nrow, ncol, values)
    };
    if nrow < 2 || ncol < 2 {
        return Err(format!(
            "{}: {nrow} × {ncol} samples; a height field needs at least 2 × 2",
            path.display()
        ));
    }
    Ok(Elevation {
        nrow,
        ncol,
        rows_from_minus_y,
    })
}
