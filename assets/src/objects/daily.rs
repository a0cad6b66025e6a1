//! Daily objects standing in for YCB: parametric families a person recognises, each a signed
//! distance function with randomized proportions, meshed by marching tetrahedra.

use glam::{DVec2, DVec3};
use inhand_core::geometry::TriMesh;
use rand::Rng;

use super::surface::{largest_mesh_component, marching_tetrahedra, ScalarGrid};

/// The families, in the order objects cycle through them.
pub const CLASSES: [&str; 11] = [
    "box", "can", "ball", "capsule", "mug", "bowl", "knife", "fork", "plate", "l_shape", "t_shape",
];

/// Meshing settings.
#[derive(Clone, Debug, PartialEq)]
pub struct DailyConfig {
    /// Grid cells along the longest side.
    pub resolution: usize,
    /// Fewest grid cells along any side (keeps thin parts like blades and plates solid).
    pub min_cells: usize,
}

impl Default for DailyConfig {
    fn default() -> Self {
        Self {
            resolution: 56,
            min_cells: 22,
        }
    }
}

impl DailyConfig {
    /// Coarser meshes for tests and previews.
    pub fn fast() -> Self {
        Self {
            resolution: 36,
            min_cells: 18,
        }
    }
}

fn sd_box(p: DVec3, half: DVec3) -> f64 {
    let q = p.abs() - half;
    q.max(DVec3::ZERO).length() + q.max_element().min(0.0)
}

fn sd_round_box(p: DVec3, half: DVec3, r: f64) -> f64 {
    sd_box(p, half - DVec3::splat(r)) - r
}

/// Cylinder along z.
fn sd_cylinder(p: DVec3, radius: f64, half_height: f64) -> f64 {
    let d = DVec2::new(
        DVec2::new(p.x, p.y).length() - radius,
        p.z.abs() - half_height,
    );
    d.max_element().min(0.0) + d.max(DVec2::ZERO).length()
}

/// Capsule along z.
fn sd_capsule(p: DVec3, radius: f64, half_length: f64) -> f64 {
    (p - DVec3::new(0.0, 0.0, p.z.clamp(-half_length, half_length))).length() - radius
}

/// Torus in the plane normal to `axis` (0 = x, 1 = y, 2 = z) through the origin.
fn sd_torus(p: DVec3, axis: usize, major: f64, minor: f64) -> f64 {
    let (a, b, c) = match axis {
        0 => (p.y, p.z, p.x),
        1 => (p.x, p.z, p.y),
        _ => (p.x, p.y, p.z),
    };
    DVec2::new(DVec2::new(a, b).length() - major, c).length() - minor
}

/// Approximate ellipsoid distance (exact zero set).
fn sd_ellipsoid(p: DVec3, radii: DVec3) -> f64 {
    let k0 = (p / radii).length();
    let k1 = (p / (radii * radii)).length();
    if k1 > 0.0 {
        k0 * (k0 - 1.0) / k1
    } else {
        -radii.min_element()
    }
}

/// An implicit solid: distance function and a box that contains it.
struct Solid {
    sdf: Box<dyn Fn(DVec3) -> f64>,
    lo: DVec3,
    hi: DVec3,
}

fn u<R: Rng + ?Sized>(rng: &mut R, lo: f64, hi: f64) -> f64 {
    lo + (hi - lo) * rng.gen::<f64>()
}

fn family<R: Rng + ?Sized>(class: &str, rng: &mut R) -> Option<Solid> {
    let sym = |h: DVec3| (-h, h);
    Some(match class {
        "box" => {
            let h = DVec3::new(1.0, u(rng, 0.3, 1.0), u(rng, 0.15, 0.8));
            let r = 0.06 * h.min_element();
            let (lo, hi) = sym(h);
            Solid {
                sdf: Box::new(move |p| sd_round_box(p, h, r)),
                lo,
                hi,
            }
        }
        "can" => {
            let (r, hh) = (1.0, u(rng, 0.4, 2.0));
            let (lo, hi) = sym(DVec3::new(r, r, hh));
            Solid {
                sdf: Box::new(move |p| sd_cylinder(p, r, hh)),
                lo,
                hi,
            }
        }
        "ball" => {
            let radii = DVec3::new(1.0, u(rng, 0.75, 1.0), u(rng, 0.75, 1.0));
            let (lo, hi) = sym(radii);
            Solid {
                sdf: Box::new(move |p| sd_ellipsoid(p, radii)),
                lo,
                hi,
            }
        }
        "capsule" => {
            let (r, hl) = (1.0, u(rng, 0.3, 2.5));
            let (lo, hi) = sym(DVec3::new(r, r, r + hl));
            Solid {
                sdf: Box::new(move |p| sd_capsule(p, r, hl)),
                lo,
                hi,
            }
        }
        "mug" => {
            let (r, hh) = (1.0, u(rng, 0.9, 1.4));
            let wall = u(rng, 0.09, 0.14);
            let (hr, hminor) = (u(rng, 0.45, 0.6) * hh, u(rng, 0.1, 0.15));
            let body = move |p: DVec3| sd_cylinder(p, r, hh);
            // The cavity starts above a solid bottom and opens through the top.
            let cavity =
                move |p: DVec3| sd_cylinder(p - DVec3::new(0.0, 0.0, wall + 0.2), r - wall, hh);
            let handle = move |p: DVec3| sd_torus(p - DVec3::new(r, 0.0, 0.0), 1, hr, hminor);
            let sdf = move |p: DVec3| {
                let shell = body(p).max(-cavity(p));
                shell.min(handle(p).max(-cavity(p)))
            };
            let lo = DVec3::new(-r, -r, -hh);
            let hi = DVec3::new(r + hr + hminor, r, hh);
            Solid {
                sdf: Box::new(sdf),
                lo,
                hi,
            }
        }
        "bowl" => {
            let (r, t) = (1.0, u(rng, 0.06, 0.1));
            let cut = u(rng, -0.15, 0.15);
            let foot_r = u(rng, 0.35, 0.5);
            let sdf = move |p: DVec3| {
                let shell = ((p.length() - r).abs() - t).max(p.z - cut);
                let foot = sd_cylinder(p - DVec3::new(0.0, 0.0, -r + 0.02), foot_r, 0.06);
                shell.min(foot)
            };
            let lo = DVec3::new(-r - t, -r - t, -r - t - 0.06);
            let hi = DVec3::new(r + t, r + t, cut);
            Solid {
                sdf: Box::new(sdf),
                lo,
                hi,
            }
        }
        "knife" => {
            let blade_w = u(rng, 0.08, 0.13);
            let blade_t = u(rng, 0.012, 0.02);
            let handle = DVec3::new(0.35, u(rng, 0.05, 0.08), u(rng, 0.03, 0.045));
            let sdf = move |p: DVec3| {
                let h = sd_round_box(p - DVec3::new(-1.0 + handle.x, 0.0, 0.0), handle, 0.02);
                let blade_c = DVec3::new(0.35 - 0.3, blade_w * 0.5 - handle.y, 0.0);
                let blade = sd_box(p - blade_c, DVec3::new(0.95 - 0.3, blade_w, blade_t));
                // A slanted cut makes the pointed tip.
                let tip = (DVec2::new(p.x - 1.0, p.y - blade_c.y - blade_w)
                    .dot(DVec2::new(blade_w * 2.0, 0.6).normalize()))
                .max(-1.0);
                h.min(blade.max(tip))
            };
            let lo = DVec3::new(-1.0, -handle.y - 0.2, -handle.z);
            let hi = DVec3::new(1.0, handle.y + 0.25, handle.z);
            Solid {
                sdf: Box::new(sdf),
                lo,
                hi,
            }
        }
        "fork" => {
            let tines = rng.gen_range(3..=4);
            let head_w = u(rng, 0.12, 0.16);
            let t = u(rng, 0.02, 0.03);
            let sdf = move |p: DVec3| {
                let handle = sd_round_box(
                    p - DVec3::new(-0.45, 0.0, 0.0),
                    DVec3::new(0.55, 0.05, t),
                    0.015,
                );
                let neck = sd_box(
                    p - DVec3::new(0.25, 0.0, 0.0),
                    DVec3::new(0.16, head_w * 0.6, t),
                );
                let mut best = handle.min(neck);
                let pitch = 2.0 * head_w / tines as f64;
                for k in 0..tines {
                    let y = -head_w + pitch * (k as f64 + 0.5);
                    let tine = sd_box(
                        p - DVec3::new(0.68, y, 0.0),
                        DVec3::new(0.3, pitch * 0.22, t),
                    );
                    best = best.min(tine);
                }
                best
            };
            let lo = DVec3::new(-1.0, -head_w - 0.01, -t - 0.01);
            let hi = DVec3::new(0.99, head_w + 0.01, t + 0.01);
            Solid {
                sdf: Box::new(sdf),
                lo,
                hi,
            }
        }
        "plate" => {
            let t = u(rng, 0.025, 0.04);
            let rim = u(rng, 0.04, 0.06);
            let sdf = move |p: DVec3| {
                let disc = sd_cylinder(p, 1.0 - rim, t);
                let ring = sd_torus(p - DVec3::new(0.0, 0.0, rim * 0.6), 2, 1.0 - rim, rim);
                disc.min(ring)
            };
            let (lo, hi) = (
                DVec3::new(-1.0, -1.0, -t.max(rim)),
                DVec3::new(1.0, 1.0, rim * 1.7),
            );
            Solid {
                sdf: Box::new(sdf),
                lo,
                hi,
            }
        }
        "l_shape" | "t_shape" => {
            let t = u(rng, 0.15, 0.3);
            let d = u(rng, 0.15, 0.5);
            let stem = u(rng, 0.6, 1.4);
            let l = class == "l_shape";
            let bar_x = if l { -1.0 + t } else { 0.0 };
            let sdf = move |p: DVec3| {
                let bar = sd_round_box(
                    p - DVec3::new(0.0, stem - t, 0.0),
                    DVec3::new(1.0, t, d),
                    0.02,
                );
                let leg = sd_round_box(
                    p - DVec3::new(bar_x, 0.0, 0.0),
                    DVec3::new(t, stem, d),
                    0.02,
                );
                bar.min(leg)
            };
            let lo = DVec3::new(-1.0, -stem, -d);
            let hi = DVec3::new(1.0, stem, d);
            Solid {
                sdf: Box::new(sdf),
                lo,
                hi,
            }
        }
        _ => return None,
    })
}

/// Meshes one object of `class` with proportions drawn from `rng` (not yet normalized).
/// `class` must be one of [`CLASSES`]; anything else yields `None`.
pub fn daily_mesh<R: Rng + ?Sized>(
    class: &str,
    rng: &mut R,
    config: &DailyConfig,
) -> Option<TriMesh> {
    let solid = family(class, rng)?;
    let extent = solid.hi - solid.lo;
    let h = extent.max_element() / config.resolution as f64;
    // Cells per axis, plus two cells of margin on each side so the border is outside.
    let cells = extent
        .to_array()
        .map(|e| ((e / h).ceil() as usize).max(config.min_cells));
    let spacing = DVec3::from_array([0, 1, 2].map(|a| extent[a] / cells[a] as f64));
    let dims = cells.map(|c| c + 5);
    let origin = solid.lo - 2.0 * spacing;
    let mut values = Vec::with_capacity(dims[0] * dims[1] * dims[2]);
    for k in 0..dims[2] {
        for j in 0..dims[1] {
            for i in 0..dims[0] {
                let p = origin + DVec3::new(i as f64, j as f64, k as f64) * spacing;
                values.push(-(solid.sdf)(p));
            }
        }
    }
    let grid = ScalarGrid {
        dims,
        values: &values,
        origin,
        spacing,
    };
    Some(largest_mesh_component(&marching_tetrahedra(&grid, 0.0)))
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn every_class_meshes_closed_with_volume() {
        for (i, class) in CLASSES.iter().enumerate() {
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(i as u64);
            let mesh = daily_mesh(class, &mut rng, &DailyConfig::fast()).unwrap();
            mesh.validate_closed_manifold()
                .unwrap_or_else(|e| panic!("{class}: {e}"));
        }
        assert!(daily_mesh(
            "spoon",
            &mut rand::rngs::StdRng::seed_from_u64(0),
            &DailyConfig::fast()
        )
        .is_none());
    }
}
