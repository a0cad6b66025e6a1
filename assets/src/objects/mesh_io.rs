//! Mesh files: OBJ (read/write) and STL (ASCII and binary, read). Our own small parsers:
//! only geometry is read (`v` and `f` records; texture and normal indices are ignored).
//!
//! Every coordinate must be finite and at most [`MAX_MESH_COORDINATE`] in magnitude; a file
//! breaking that is a [`MeshIoError::Coordinate`] error naming the file, the line (or binary
//! STL facet) and the value.

use std::io::Write;
use std::path::Path;

use glam::DVec3;
use inhand_core::geometry::TriMesh;
use thiserror::Error;

use super::{coordinate_message, MAX_MESH_COORDINATE};

/// Why a mesh file could not be read.
#[derive(Debug, Error)]
pub enum MeshIoError {
    /// The file cannot be read.
    #[error("cannot read {path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The I/O error.
        #[source]
        source: std::io::Error,
    },
    /// The file's content is malformed.
    #[error("{path}:{line}: {reason}")]
    Parse {
        /// The file.
        path: String,
        /// Line (or facet) of the error.
        line: usize,
        /// What is wrong.
        reason: String,
    },
    /// The file extension is neither `.obj` nor `.stl`.
    #[error("{path}: not a mesh format we read (want .obj or .stl)")]
    UnsupportedFormat {
        /// The file.
        path: String,
    },
    /// A coordinate that is NaN, infinite or beyond [`MAX_MESH_COORDINATE`].
    #[error("{path}: {}", coordinate_message(.location, *.value))]
    Coordinate {
        /// The file.
        path: String,
        /// `line N` (text formats) or `facet N` (binary STL).
        location: String,
        /// The coordinate.
        value: f64,
    },
}

/// Reads an `.obj` or `.stl` file (by extension, case-insensitive).
pub fn read_mesh(path: &Path) -> Result<TriMesh, MeshIoError> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(|e| e.to_ascii_lowercase());
    let name = path.display().to_string();
    if !matches!(ext.as_deref(), Some("obj" | "stl")) {
        return Err(MeshIoError::UnsupportedFormat { path: name });
    }
    let bytes = std::fs::read(path).map_err(|source| MeshIoError::Io {
        path: name.clone(),
        source,
    })?;
    if ext.as_deref() == Some("obj") {
        parse_obj(&String::from_utf8_lossy(&bytes), &name)
    } else {
        parse_stl(&bytes, &name)
    }
}

/// Parses OBJ text. Polygons are fan-triangulated; negative (relative) indices are honoured.
pub fn parse_obj(text: &str, path: &str) -> Result<TriMesh, MeshIoError> {
    let err = |line: usize, reason: String| MeshIoError::Parse {
        path: path.to_string(),
        line,
        reason,
    };
    let mut mesh = TriMesh::default();
    for (n, raw) in text.lines().enumerate() {
        let line_no = n + 1;
        let line = raw.split('#').next().unwrap_or("").trim();
        let mut fields = line.split_whitespace();
        match fields.next() {
            Some("v") => {
                let mut xyz = [0.0; 3];
                for c in &mut xyz {
                    let f = fields
                        .next()
                        .ok_or_else(|| err(line_no, "vertex needs 3 coordinates".into()))?;
                    *c = f
                        .parse::<f64>()
                        .map_err(|_| err(line_no, format!("bad coordinate `{f}`")))?;
                    check_coordinate(*c, path, || format!("line {line_no}"))?;
                }
                mesh.vertices_m.push(DVec3::from_array(xyz));
            }
            Some("f") => {
                let mut poly = Vec::new();
                for f in fields {
                    let first = f.split('/').next().unwrap_or("");
                    let i: i64 = first
                        .parse()
                        .map_err(|_| err(line_no, format!("bad face index `{f}`")))?;
                    let count = mesh.vertices_m.len() as i64;
                    let idx = if i > 0 { i - 1 } else { count + i };
                    if i == 0 || idx < 0 || idx >= count {
                        return Err(err(
                            line_no,
                            format!("face index {i} out of range (have {count} vertices)"),
                        ));
                    }
                    poly.push(idx as u32);
                }
                if poly.len() < 3 {
                    return Err(err(line_no, "face needs at least 3 vertices".into()));
                }
                for k in 1..poly.len() - 1 {
                    mesh.triangles.push([poly[0], poly[k], poly[k + 1]]);
                }
            }
            _ => {}
        }
    }
    Ok(mesh)
}

/// Parses STL, binary or ASCII. Every facet gets its own three vertices (weld afterwards).
pub fn parse_stl(bytes: &[u8], path: &str) -> Result<TriMesh, MeshIoError> {
    let err = |line: usize, reason: String| MeshIoError::Parse {
        path: path.to_string(),
        line,
        reason,
    };
    // Binary STL: 80-byte header, u32 count, 50 bytes per facet. Its size is exact; ASCII
    // files start with "solid" but so do some binary headers, hence the size test first.
    if bytes.len() >= 84 {
        let count = u32::from_le_bytes([bytes[80], bytes[81], bytes[82], bytes[83]]) as usize;
        if count.checked_mul(50).and_then(|b| b.checked_add(84)) == Some(bytes.len()) {
            let mut mesh = TriMesh::default();
            for f in 0..count {
                let base = 84 + 50 * f + 12;
                for c in 0..3 {
                    let mut xyz = [0.0; 3];
                    for (a, v) in xyz.iter_mut().enumerate() {
                        let o = base + 12 * c + 4 * a;
                        *v = f32::from_le_bytes([
                            bytes[o],
                            bytes[o + 1],
                            bytes[o + 2],
                            bytes[o + 3],
                        ]) as f64;
                        check_coordinate(*v, path, || format!("facet {f}"))?;
                    }
                    mesh.vertices_m.push(DVec3::from_array(xyz));
                }
                let b = (3 * f) as u32;
                mesh.triangles.push([b, b + 1, b + 2]);
            }
            return Ok(mesh);
        }
    }
    let text = std::str::from_utf8(bytes)
        .map_err(|_| err(0, "neither a well-sized binary STL nor ASCII text".into()))?;
    if !text.trim_start().starts_with("solid") {
        return Err(err(1, "ASCII STL must start with `solid`".into()));
    }
    let mut mesh = TriMesh::default();
    let mut facet: Vec<DVec3> = Vec::new();
    for (n, raw) in text.lines().enumerate() {
        let mut fields = raw.split_whitespace();
        match fields.next() {
            Some("vertex") => {
                let mut xyz = [0.0; 3];
                for c in &mut xyz {
                    let f = fields
                        .next()
                        .ok_or_else(|| err(n + 1, "vertex needs 3 coordinates".into()))?;
                    *c = f
                        .parse()
                        .map_err(|_| err(n + 1, format!("bad coordinate `{f}`")))?;
                    check_coordinate(*c, path, || format!("line {}", n + 1))?;
                }
                facet.push(DVec3::from_array(xyz));
            }
            Some("endfacet") => {
                if facet.len() != 3 {
                    return Err(err(
                        n + 1,
                        format!("facet has {} vertices, want 3", facet.len()),
                    ));
                }
                let b = mesh.vertices_m.len() as u32;
                mesh.vertices_m.append(&mut facet);
                mesh.triangles.push([b, b + 1, b + 2]);
            }
            _ => {}
        }
    }
    Ok(mesh)
}

fn check_coordinate(
    value: f64,
    path: &str,
    location: impl FnOnce() -> String,
) -> Result<(), MeshIoError> {
    if value.abs() <= MAX_MESH_COORDINATE {
        Ok(())
    } else {
        Err(MeshIoError::Coordinate {
            path: path.to_string(),
            location: location(),
            value,
        })
    }
}

/// Writes one mesh as OBJ text.
pub fn write_obj<W: Write>(out: &mut W, mesh: &TriMesh) -> std::io::Result<()> {
    write_obj_groups(out, &[("mesh".to_string(), mesh)])
}

/// Writes several named meshes (`o` groups) into one OBJ, e.g. a compound of hulls.
pub fn write_obj_groups<W: Write>(
    out: &mut W,
    groups: &[(String, &TriMesh)],
) -> std::io::Result<()> {
    let mut offset = 1u64;
    for (name, mesh) in groups {
        writeln!(out, "o {name}")?;
        for v in &mesh.vertices_m {
            // `{:?}` prints the shortest string that parses back to the same f64.
            writeln!(out, "v {:?} {:?} {:?}", v.x, v.y, v.z)?;
        }
        for t in &mesh.triangles {
            let [a, b, c] = t.map(|i| i as u64 + offset);
            writeln!(out, "f {a} {b} {c}")?;
        }
        offset += mesh.vertices_m.len() as u64;
    }
    Ok(())
}

/// Writes a binary STL (used by tests and for users who want STL).
pub fn write_stl_binary<W: Write>(out: &mut W, mesh: &TriMesh) -> std::io::Result<()> {
    out.write_all(&[0u8; 80])?;
    out.write_all(&(mesh.triangles.len() as u32).to_le_bytes())?;
    for t in 0..mesh.triangles.len() {
        let [a, b, c] = mesh.corners(t);
        let n = (b - a).cross(c - a).normalize_or_zero();
        for v in [n, a, b, c] {
            for x in v.to_array() {
                out.write_all(&(x as f32).to_le_bytes())?;
            }
        }
        out.write_all(&[0u8; 2])?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tetra() -> TriMesh {
        TriMesh::new(
            vec![
                DVec3::ZERO,
                DVec3::X * 0.1,
                DVec3::Y * 0.1,
                DVec3::new(0.0, 0.0, 0.1),
            ],
            vec![[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]],
        )
    }

    #[test]
    fn obj_round_trip_is_exact() {
        let mesh = tetra();
        let mut buf = Vec::new();
        write_obj(&mut buf, &mesh).unwrap();
        let back = parse_obj(std::str::from_utf8(&buf).unwrap(), "t.obj").unwrap();
        assert_eq!(back, mesh);
        back.validate_closed_manifold().unwrap();
    }

    #[test]
    fn obj_polygons_slashes_and_negative_indices() {
        let text = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nf 1/1/1 2/1/1 3//1 4\nf -4 -2 -1\n";
        let m = parse_obj(text, "q.obj").unwrap();
        assert_eq!(m.triangles, vec![[0, 1, 2], [0, 2, 3], [0, 2, 3]]);
    }

    #[test]
    fn stl_binary_and_ascii_round_trip() {
        let mesh = tetra();
        let mut buf = Vec::new();
        write_stl_binary(&mut buf, &mesh).unwrap();
        let back = parse_stl(&buf, "t.stl").unwrap().weld(1e-9);
        assert_eq!(back.triangles.len(), 4);
        assert_eq!(back.vertices_m.len(), 4);
        assert!((back.signed_volume_m3() - mesh.signed_volume_m3()).abs() < 1e-9);

        let mut ascii = String::from("solid t\n");
        for t in 0..mesh.triangles.len() {
            ascii.push_str("facet normal 0 0 0\n outer loop\n");
            for v in mesh.corners(t) {
                ascii.push_str(&format!("  vertex {} {} {}\n", v.x, v.y, v.z));
            }
            ascii.push_str(" endloop\nendfacet\n");
        }
        ascii.push_str("endsolid t\n");
        let back = parse_stl(ascii.as_bytes(), "a.stl").unwrap().weld(1e-12);
        assert_eq!(back.vertices_m.len(), 4);
        back.validate_closed_manifold().unwrap();
    }

    #[test]
    fn malformed_files_give_typed_errors() {
        let e = parse_obj("v 0 0\n", "x.obj").unwrap_err();
        assert!(matches!(e, MeshIoError::Parse { line: 1, .. }), "{e}");
        let e = parse_obj("v 0 0 0\nf 1 2 3\n", "x.obj").unwrap_err();
        assert!(matches!(e, MeshIoError::Parse { line: 2, .. }), "{e}");
        let e = parse_obj("v 0 0 zero\n", "x.obj").unwrap_err();
        assert!(matches!(e, MeshIoError::Parse { .. }));
        let e = parse_stl(&[0xff, 0xfe, 0x00, 0x01], "x.stl").unwrap_err();
        assert!(matches!(e, MeshIoError::Parse { .. }), "{e}");
        let e = parse_stl(b"solid x\nfacet\nvertex 0 0 0\nendfacet\n", "x.stl").unwrap_err();
        assert!(matches!(e, MeshIoError::Parse { line: 4, .. }), "{e}");
        let e = read_mesh(Path::new("/nonexistent/mesh.obj")).unwrap_err();
        assert!(matches!(e, MeshIoError::Io { .. }));
        let e = read_mesh(Path::new("mesh.ply")).unwrap_err();
        assert!(matches!(e, MeshIoError::UnsupportedFormat { .. }));
    }
}
