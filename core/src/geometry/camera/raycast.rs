//! Ray casting: one ray per pixel against the parts at their world poses, rows in parallel.
//!
//! Per frame, each part's world bounding box is projected into the image and the part is
//! listed in the 16×16-pixel tiles it may cover; a pixel only tests its tile's parts. Every
//! pixel is computed on its own in a fixed order, so images do not depend on the thread count.

use glam::{DMat3, DVec3};
use parry3d::math::Vector;
use parry3d::query::{Ray, RayCast};
use rayon::prelude::*;

use super::visual::{Paint, PartShape, VisualModel};
use super::{Camera, CameraError, RgbdImage};
use crate::math::Pose;

/// Tile side for binning parts, pixels.
const TILE_PX: u32 = 16;

/// One part placed in the world for one frame.
struct Placed {
    position: DVec3,
    rotation: DMat3,
    shape_index: usize,
}

impl VisualModel {
    /// Renders what `camera` sees with every body at `body_poses` (world frame, one per body,
    /// in scene order: [`crate::kinematics::body_poses`] of a state, or a simulator's).
    pub fn render(&self, camera: &Camera, body_poses: &[Pose]) -> Result<RgbdImage, CameraError> {
        if body_poses.len() != self.num_bodies() {
            return Err(CameraError::WrongPoseCount {
                expected: self.num_bodies(),
                got: body_poses.len(),
            });
        }
        let placed: Vec<Placed> = self
            .parts()
            .iter()
            .enumerate()
            .map(|(i, p)| {
                let world = match p.body {
                    Some(b) => body_poses[b].compose(&p.pose_in_body),
                    None => p.pose_in_body,
                };
                Placed {
                    position: world.position_m,
                    rotation: DMat3::from_quat(world.rotation),
                    shape_index: i,
                }
            })
            .collect();
        let (w, h) = (camera.width_px(), camera.height_px());
        let tiles = bin_parts(self, camera, &placed);
        let tiles_x = w.div_ceil(TILE_PX) as usize;
        let ambient = self.colours().ambient as f64;
        let max_depth = camera.config().max_depth_m;
        let mut pixels = vec![(0.0f32, [0u8; 3], RgbdImage::NO_HIT); w as usize * h as usize];
        pixels
            .par_chunks_mut(w as usize)
            .enumerate()
            .for_each(|(v, row)| {
                let tile_row = v / TILE_PX as usize;
                for (u, px) in row.iter_mut().enumerate() {
                    let candidates = &tiles[tile_row * tiles_x + u / TILE_PX as usize];
                    if candidates.is_empty() {
                        continue;
                    }
                    let ray = camera.ray_m_per_m(u as f64 + 0.5, v as f64 + 0.5);
                    let len = ray.length();
                    let dir = ray / len;
                    let mut best = max_depth * len;
                    // (part, world normal, hit point in the part's frame)
                    let mut hit: Option<(u32, DVec3, DVec3)> = None;
                    for &k in candidates {
                        let p = &placed[k as usize];
                        let shape = &self.parts()[p.shape_index].shape;
                        let inv = p.rotation.transpose();
                        let o = inv * (camera.position_m() - p.position);
                        let d = inv * dir;
                        if let Some((t, n)) = intersect(shape, o, d, best) {
                            if t < best {
                                best = t;
                                hit = Some((k, p.rotation * n, o + d * t));
                            }
                        }
                    }
                    if let Some((k, normal, local)) = hit {
                        let part = &self.parts()[k as usize];
                        let rgb = match part.paint {
                            Paint::Solid => part.rgb,
                            paint => {
                                let in_body = part.pose_in_body.position_m
                                    + part.pose_in_body.rotation * local;
                                paint.colour(part.rgb, in_body)
                            }
                        };
                        let n = normal.normalize_or_zero();
                        let shade = ambient + (1.0 - ambient) * n.dot(dir).abs();
                        *px = (
                            (best / len) as f32,
                            rgb.map(|c| (c as f64 * shade * 255.0).round().clamp(0.0, 255.0) as u8),
                            k,
                        );
                    }
                }
            });
        let mut image = RgbdImage::empty(w, h);
        for (i, (d, c, k)) in pixels.into_iter().enumerate() {
            image.depth_m[i] = d;
            image.rgb[i] = c;
            image.part[i] = k;
        }
        Ok(image)
    }
}

/// For every tile, the parts whose projected world box may cover it, in part order.
fn bin_parts(model: &VisualModel, camera: &Camera, placed: &[Placed]) -> Vec<Vec<u32>> {
    let (w, h) = (camera.width_px(), camera.height_px());
    let (tx, ty) = (w.div_ceil(TILE_PX), h.div_ceil(TILE_PX));
    let mut tiles = vec![Vec::new(); (tx * ty) as usize];
    for (k, p) in placed.iter().enumerate() {
        let shape = &model.parts()[p.shape_index].shape;
        let rect = shape
            .local_bounds()
            .and_then(|(lo, hi)| screen_rect(camera, p, lo, hi));
        let (u0, u1, v0, v1) = match rect {
            Some(r) => r,
            None if shape.local_bounds().is_some() => continue,
            None => (0.0, w as f64, 0.0, h as f64),
        };
        let to_tile = |x: f64, n: u32| ((x / TILE_PX as f64).floor().max(0.0) as u32).min(n - 1);
        if u1 < 0.0 || v1 < 0.0 || u0 > w as f64 || v0 > h as f64 {
            continue;
        }
        for j in to_tile(v0, ty)..=to_tile(v1, ty) {
            for i in to_tile(u0, tx)..=to_tile(u1, tx) {
                tiles[(j * tx + i) as usize].push(k as u32);
            }
        }
    }
    tiles
}

/// Pixel rectangle `(u0, u1, v0, v1)` covering a placed local box, the whole image when the
/// box reaches behind the camera, `None` when the box is entirely behind it.
fn screen_rect(camera: &Camera, p: &Placed, lo: DVec3, hi: DVec3) -> Option<(f64, f64, f64, f64)> {
    let (w, h) = (camera.width_px() as f64, camera.height_px() as f64);
    let mut rect = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    let mut behind = 0;
    for c in 0..8 {
        let local = DVec3::new(
            if c & 1 == 0 { lo.x } else { hi.x },
            if c & 2 == 0 { lo.y } else { hi.y },
            if c & 4 == 0 { lo.z } else { hi.z },
        );
        match camera.project(p.position + p.rotation * local) {
            Some((u, v, _)) => {
                rect = (rect.0.min(u), rect.1.max(u), rect.2.min(v), rect.3.max(v));
            }
            None => behind += 1,
        }
    }
    match behind {
        0 => Some((rect.0 - 1.0, rect.1 + 1.0, rect.2 - 1.0, rect.3 + 1.0)),
        8 => None,
        _ => Some((0.0, w, 0.0, h)),
    }
}

/// First entry of the ray `o + t·d` (local frame, `d` unit) into a part, with the local
/// outward normal there, if before `max_t`.
fn intersect(shape: &PartShape, o: DVec3, d: DVec3, max_t: f64) -> Option<(f64, DVec3)> {
    let hit = match shape {
        PartShape::Sphere { radius_m } => sphere(o, d, DVec3::ZERO, *radius_m),
        PartShape::Capsule {
            radius_m,
            half_length_m,
        } => capsule(o, d, *radius_m, *half_length_m),
        PartShape::Box { half_extents_m } => cuboid(o, d, *half_extents_m),
        PartShape::Plane => (o.z > 0.0 && d.z < 0.0).then(|| (-o.z / d.z, DVec3::Z)),
        PartShape::Mesh(mesh) => {
            let f = |v: DVec3| Vector::new(v.x as f32, v.y as f32, v.z as f32);
            mesh.cast_local_ray_and_get_normal(&Ray::new(f(o), f(d)), max_t as f32, false)
                .map(|i| {
                    let n = i.normal;
                    (
                        i.time_of_impact as f64,
                        DVec3::new(n.x as f64, n.y as f64, n.z as f64),
                    )
                })
        }
    }?;
    (hit.0 >= 0.0 && hit.0 < max_t).then_some(hit)
}

/// Entry into a ball of radius `r` at `c` (none when starting inside).
fn sphere(o: DVec3, d: DVec3, c: DVec3, r: f64) -> Option<(f64, DVec3)> {
    let oc = o - c;
    let b = oc.dot(d);
    let disc = b * b - (oc.length_squared() - r * r);
    if disc < 0.0 {
        return None;
    }
    let t = -b - disc.sqrt();
    (t >= 0.0).then(|| (t, (oc + d * t) / r))
}

/// Entry into a capsule along z: the nearest entry into its cylinder side (within the
/// segment) and its two end balls, whose union it is.
fn capsule(o: DVec3, d: DVec3, r: f64, half: f64) -> Option<(f64, DVec3)> {
    let mut best: Option<(f64, DVec3)> = None;
    let mut keep = |hit: Option<(f64, DVec3)>| {
        if let Some(h) = hit {
            if best.is_none_or(|b| h.0 < b.0) {
                best = Some(h);
            }
        }
    };
    let a = d.x * d.x + d.y * d.y;
    if a > 1e-18 {
        let b = o.x * d.x + o.y * d.y;
        let disc = b * b - a * (o.x * o.x + o.y * o.y - r * r);
        if disc >= 0.0 {
            let t = (-b - disc.sqrt()) / a;
            let p = o + d * t;
            if t >= 0.0 && p.z.abs() <= half {
                keep(Some((t, DVec3::new(p.x, p.y, 0.0) / r)));
            }
        }
    }
    keep(sphere(o, d, DVec3::new(0.0, 0.0, half), r));
    keep(sphere(o, d, DVec3::new(0.0, 0.0, -half), r));
    best
}

/// Entry into an axis-aligned box `[-h, h]` (slab method).
fn cuboid(o: DVec3, d: DVec3, h: DVec3) -> Option<(f64, DVec3)> {
    let (mut t0, mut t1) = (f64::NEG_INFINITY, f64::INFINITY);
    let mut normal = DVec3::ZERO;
    for axis in 0..3 {
        let (oa, da, ha) = (o[axis], d[axis], h[axis]);
        if da.abs() < 1e-300 {
            if oa.abs() > ha {
                return None;
            }
            continue;
        }
        let (mut near, mut far) = ((-ha - oa) / da, (ha - oa) / da);
        let mut n = DVec3::ZERO;
        n[axis] = -da.signum();
        if near > far {
            std::mem::swap(&mut near, &mut far);
        }
        if near > t0 {
            t0 = near;
            normal = n;
        }
        t1 = t1.min(far);
        if t0 > t1 {
            return None;
        }
    }
    (t0 >= 0.0).then_some((t0, normal))
}

/// Splats coloured points into `camera`'s image: each point a square of side
/// `2·radius_m·focal/depth` pixels (at least one pixel), nearest point wins per pixel. The
/// `part` channel holds the point index. Colours are linear RGB in `[0, 1]`.
pub fn render_points(
    camera: &Camera,
    points_m: &[[f32; 3]],
    rgb: &[[f32; 3]],
    radius_m: f64,
) -> Result<RgbdImage, CameraError> {
    if rgb.len() != points_m.len() {
        return Err(CameraError::WrongColourCount {
            expected: points_m.len(),
            got: rgb.len(),
        });
    }
    let (w, h) = (camera.width_px(), camera.height_px());
    let mut image = RgbdImage::empty(w, h);
    for (i, (p, c)) in points_m.iter().zip(rgb).enumerate() {
        let world = DVec3::new(p[0] as f64, p[1] as f64, p[2] as f64);
        let Some((u, v, depth)) = camera.project(world) else {
            continue;
        };
        if depth > camera.config().max_depth_m {
            continue;
        }
        let half = (radius_m * camera.focal_px() / depth).max(0.5);
        let clamp = |x: f64, n: u32| x.clamp(0.0, n as f64 - 1.0) as u32;
        if u + half < 0.0 || v + half < 0.0 || u - half >= w as f64 || v - half >= h as f64 {
            continue;
        }
        let colour = c.map(|x| (x.clamp(0.0, 1.0) * 255.0).round() as u8);
        for y in clamp(v - half, h)..=clamp(v + half - 1e-9, h) {
            for x in clamp(u - half, w)..=clamp(u + half - 1e-9, w) {
                let k = image.index(x, y);
                let d = image.depth_m[k];
                if d == 0.0 || (depth as f32) < d {
                    image.depth_m[k] = depth as f32;
                    image.rgb[k] = colour;
                    image.part[k] = i as u32;
                }
            }
        }
    }
    Ok(image)
}
