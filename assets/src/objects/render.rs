//! A small software rasterizer for contact sheets: orthographic view, z-buffer, flat Lambert
//! shading, a 3×5 pixel font for labels, PNG output via `image`.

use std::path::Path;

use glam::{DQuat, DVec3};
use image::{Rgb, RgbImage};
use inhand_core::geometry::TriMesh;

use super::{ObjectSet, ObjectsError};

/// Smallest picture size, pixels (room for a label).
pub const MIN_CELL_PX: u32 = 32;
/// Largest picture size, pixels.
pub const MAX_CELL_PX: u32 = 2048;
/// Largest sheet width or height, pixels (what common PNG viewers open).
pub const MAX_SHEET_SIDE_PX: u64 = 16_384;
/// Largest sheet, pixels in all (100 Mpx: 300 MB of RGB).
pub const MAX_SHEET_PIXELS: u64 = 100_000_000;
/// Height of the label strip under each picture, pixels.
const LABEL_H: u32 = 14;

/// The `(width, height)` of a sheet of `items` pictures, or why it is refused: a cell outside
/// [`MIN_CELL_PX`]..=[`MAX_CELL_PX`], or a sheet over [`MAX_SHEET_SIDE_PX`] per side or
/// [`MAX_SHEET_PIXELS`] in all. Checked before anything is allocated.
pub fn sheet_size(items: usize, columns: u32, cell_px: u32) -> Result<(u32, u32), ObjectsError> {
    let columns = u64::from(columns.max(1));
    let rows = (items as u64).div_ceil(columns).max(1);
    let cell = u64::from(cell_px);
    let (w, h) = (columns * cell, rows * (cell + u64::from(LABEL_H)));
    let fits = (MIN_CELL_PX..=MAX_CELL_PX).contains(&cell_px)
        && w <= MAX_SHEET_SIDE_PX
        && h <= MAX_SHEET_SIDE_PX
        && w * h <= MAX_SHEET_PIXELS;
    if fits {
        Ok((w as u32, h as u32))
    } else {
        Err(ObjectsError::SheetTooLarge {
            columns,
            rows,
            cell_px,
            width: w,
            height: h,
        })
    }
}

/// One picture in a sheet: the mesh pieces (each with a colour) and a label.
pub struct SheetItem {
    /// Mesh pieces, each with its 8-bit RGB colour.
    pub pieces: Vec<(TriMesh, [u8; 3])>,
    /// Caption under the picture.
    pub label: String,
}

/// The fixed viewing rotation (a three-quarter view from above).
fn view() -> DQuat {
    DQuat::from_rotation_x(-1.0) * DQuat::from_rotation_z(0.7)
}

/// Renders the pieces centred into the square `size`×`size` cell at `(x0, y0)`.
pub fn render_into(img: &mut RgbImage, x0: u32, y0: u32, size: u32, pieces: &[(TriMesh, [u8; 3])]) {
    let rot = view();
    let mut lo = DVec3::splat(f64::INFINITY);
    let mut hi = DVec3::splat(f64::NEG_INFINITY);
    for (m, _) in pieces {
        for v in &m.vertices_m {
            let p = rot * *v;
            lo = lo.min(p);
            hi = hi.max(p);
        }
    }
    if !lo.is_finite() || !hi.is_finite() {
        return;
    }
    let extent = (hi.x - lo.x).max(hi.y - lo.y).max(1e-12);
    let scale = size as f64 * 0.86 / extent;
    let centre = (lo + hi) / 2.0;
    let to_px = |p: DVec3| {
        let q = (p - centre) * scale;
        // Screen y grows downwards; depth: larger z is nearer the viewer.
        DVec3::new(
            x0 as f64 + size as f64 / 2.0 + q.x,
            y0 as f64 + size as f64 / 2.0 - q.y,
            q.z,
        )
    };
    let light = DVec3::new(-0.4, 0.5, 1.0).normalize();
    let mut depth = vec![f64::NEG_INFINITY; (size * size) as usize];
    for (mesh, colour) in pieces {
        for t in 0..mesh.triangles.len() {
            let world = mesh.corners(t).map(|v| rot * v);
            let n = (world[1] - world[0]).cross(world[2] - world[0]);
            if n.z <= 0.0 {
                continue; // back face
            }
            let shade = 0.25 + 0.75 * n.normalize().dot(light).max(0.0);
            let c = colour.map(|ch| (ch as f64 * shade).round().clamp(0.0, 255.0) as u8);
            let [a, b, c3] = world.map(to_px);
            let min_x = a.x.min(b.x).min(c3.x).floor().max(x0 as f64) as i64;
            let max_x = a.x.max(b.x).max(c3.x).ceil().min((x0 + size - 1) as f64) as i64;
            let min_y = a.y.min(b.y).min(c3.y).floor().max(y0 as f64) as i64;
            let max_y = a.y.max(b.y).max(c3.y).ceil().min((y0 + size - 1) as f64) as i64;
            let area = (b.x - a.x) * (c3.y - a.y) - (b.y - a.y) * (c3.x - a.x);
            if area.abs() < 1e-12 {
                continue;
            }
            for py in min_y..=max_y {
                for px in min_x..=max_x {
                    let (fx, fy) = (px as f64 + 0.5, py as f64 + 0.5);
                    let w0 = ((b.x - fx) * (c3.y - fy) - (b.y - fy) * (c3.x - fx)) / area;
                    let w1 = ((c3.x - fx) * (a.y - fy) - (c3.y - fy) * (a.x - fx)) / area;
                    let w2 = 1.0 - w0 - w1;
                    if w0 < 0.0 || w1 < 0.0 || w2 < 0.0 {
                        continue;
                    }
                    let z = w0 * a.z + w1 * b.z + w2 * c3.z;
                    let slot = ((py as u32 - y0) * size + (px as u32 - x0)) as usize;
                    if z > depth[slot] {
                        depth[slot] = z;
                        img.put_pixel(px as u32, py as u32, Rgb(c));
                    }
                }
            }
        }
    }
}

/// 3×5 glyphs, rows top to bottom, `#` = ink. Unknown characters print as blanks.
fn glyph(ch: char) -> [&'static str; 5] {
    match ch.to_ascii_lowercase() {
        'a' => [".#.", "#.#", "###", "#.#", "#.#"],
        'b' => ["##.", "#.#", "##.", "#.#", "##."],
        'c' => [".##", "#..", "#..", "#..", ".##"],
        'd' => ["##.", "#.#", "#.#", "#.#", "##."],
        'e' => ["###", "#..", "##.", "#..", "###"],
        'f' => ["###", "#..", "##.", "#..", "#.."],
        'g' => [".##", "#..", "#.#", "#.#", ".##"],
        'h' => ["#.#", "#.#", "###", "#.#", "#.#"],
        'i' => ["###", ".#.", ".#.", ".#.", "###"],
        'j' => ["..#", "..#", "..#", "#.#", ".#."],
        'k' => ["#.#", "#.#", "##.", "#.#", "#.#"],
        'l' => ["#..", "#..", "#..", "#..", "###"],
        'm' => ["#.#", "###", "###", "#.#", "#.#"],
        'n' => ["##.", "#.#", "#.#", "#.#", "#.#"],
        'o' => [".#.", "#.#", "#.#", "#.#", ".#."],
        'p' => ["##.", "#.#", "##.", "#..", "#.."],
        'q' => [".#.", "#.#", "#.#", "##.", ".##"],
        'r' => ["##.", "#.#", "##.", "#.#", "#.#"],
        's' => [".##", "#..", ".#.", "..#", "##."],
        't' => ["###", ".#.", ".#.", ".#.", ".#."],
        'u' => ["#.#", "#.#", "#.#", "#.#", "###"],
        'v' => ["#.#", "#.#", "#.#", "#.#", ".#."],
        'w' => ["#.#", "#.#", "###", "###", "#.#"],
        'x' => ["#.#", "#.#", ".#.", "#.#", "#.#"],
        'y' => ["#.#", "#.#", ".#.", ".#.", ".#."],
        'z' => ["###", "..#", ".#.", "#..", "###"],
        '0' => ["###", "#.#", "#.#", "#.#", "###"],
        '1' => [".#.", "##.", ".#.", ".#.", "###"],
        '2' => ["##.", "..#", ".#.", "#..", "###"],
        '3' => ["##.", "..#", ".#.", "..#", "##."],
        '4' => ["#.#", "#.#", "###", "..#", "..#"],
        '5' => ["###", "#..", "##.", "..#", "##."],
        '6' => [".##", "#..", "###", "#.#", "###"],
        '7' => ["###", "..#", ".#.", ".#.", ".#."],
        '8' => ["###", "#.#", "###", "#.#", "###"],
        '9' => ["###", "#.#", "###", "..#", "##."],
        '_' => ["...", "...", "...", "...", "###"],
        '-' => ["...", "...", "###", "...", "..."],
        '.' => ["...", "...", "...", "...", ".#."],
        ':' => ["...", ".#.", "...", ".#.", "..."],
        _ => ["...", "...", "...", "...", "..."],
    }
}

/// Draws `text` with its top-left corner at `(x, y)`, `px` screen pixels per font pixel.
pub fn draw_text(img: &mut RgbImage, x: u32, y: u32, px: u32, text: &str, colour: [u8; 3]) {
    for (i, ch) in text.chars().enumerate() {
        let gx = x + i as u32 * 4 * px;
        for (row, bits) in glyph(ch).iter().enumerate() {
            for (col, b) in bits.chars().enumerate() {
                if b != '#' {
                    continue;
                }
                for dy in 0..px {
                    for dx in 0..px {
                        let (cx, cy) = (gx + col as u32 * px + dx, y + row as u32 * px + dy);
                        if cx < img.width() && cy < img.height() {
                            img.put_pixel(cx, cy, Rgb(colour));
                        }
                    }
                }
            }
        }
    }
}

/// A grid of rendered items with labels under each picture.
///
/// Errors (before allocating) when [`sheet_size`] refuses the size.
pub fn contact_sheet(
    items: &[SheetItem],
    columns: u32,
    cell_px: u32,
) -> Result<RgbImage, ObjectsError> {
    let (w, h) = sheet_size(items.len(), columns, cell_px)?;
    let columns = columns.max(1);
    let label_h = LABEL_H;
    let mut img = RgbImage::from_pixel(w, h, Rgb([245, 245, 240]));
    for (i, item) in items.iter().enumerate() {
        let (cx, cy) = (
            (i as u32 % columns) * cell_px,
            (i as u32 / columns) * (cell_px + label_h),
        );
        render_into(&mut img, cx, cy, cell_px, &item.pieces);
        let max_chars = ((cell_px - 4) / 8) as usize;
        let label: String = item.label.chars().take(max_chars).collect();
        draw_text(&mut img, cx + 2, cy + cell_px + 2, 2, &label, [40, 40, 40]);
    }
    Ok(img)
}

/// A distinct colour for index `i` (golden-ratio hue steps).
pub fn palette(i: usize) -> [u8; 3] {
    let h = (i as f64 * 0.618_034).fract() * 6.0;
    let x = 1.0 - (h % 2.0 - 1.0).abs();
    let (r, g, b) = match h as u32 {
        0 => (1.0, x, 0.0),
        1 => (x, 1.0, 0.0),
        2 => (0.0, 1.0, x),
        3 => (0.0, x, 1.0),
        4 => (x, 0.0, 1.0),
        _ => (1.0, 0.0, x),
    };
    [r, g, b].map(|c| (60.0 + 180.0 * c) as u8)
}

/// Writes a PNG atomically ([`inhand_core::atomic_file`]): encoded in memory first, so a
/// write error of any size is returned, and the previous file is kept on error.
pub fn save_png(img: &RgbImage, path: &Path) -> Result<(), image::ImageError> {
    let bytes = encode_png(img)?;
    inhand_core::atomic_file::write(path, &bytes).map_err(image::ImageError::IoError)
}

/// A PNG file's bytes.
pub fn encode_png<P, C>(img: &image::ImageBuffer<P, C>) -> Result<Vec<u8>, image::ImageError>
where
    P: image::PixelWithColorType,
    [P::Subpixel]: image::EncodableLayout,
    C: std::ops::Deref<Target = [P::Subpixel]>,
{
    let mut bytes = std::io::Cursor::new(Vec::new());
    img.write_to(&mut bytes, image::ImageFormat::Png)?;
    Ok(bytes.into_inner())
}

/// A contact sheet of a set's base shapes (the first `max_shapes`): the visual meshes
/// coloured by complexity bin, or with `hulls` each convex piece in its own colour.
pub fn set_contact_sheet(
    set: &ObjectSet,
    hulls: bool,
    max_shapes: usize,
    columns: u32,
    cell_px: u32,
) -> Result<RgbImage, ObjectsError> {
    let shown = set.base_shapes().len().min(max_shapes);
    sheet_size(shown, columns, cell_px)?;
    let items: Vec<SheetItem> = set
        .base_shapes()
        .iter()
        .take(max_shapes)
        .map(|b| {
            let pieces = if hulls {
                b.hulls
                    .iter()
                    .enumerate()
                    .map(|(i, h)| {
                        let mesh = TriMesh::new(h.vertices_m.clone(), h.triangles.clone());
                        (mesh, palette(i))
                    })
                    .collect()
            } else {
                vec![(b.mesh.clone(), palette(b.complexity_bin))]
            };
            let label = if b.class == "egad" {
                format!("c{:.1} h{}", b.complexity, b.hulls.len())
            } else {
                b.name.clone()
            };
            SheetItem { pieces, label }
        })
        .collect();
    contact_sheet(&items, columns, cell_px)
}
