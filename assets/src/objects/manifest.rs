//! The manifest of a set: one row per object, plus the skipped meshes, as JSON and CSV.

use std::path::Path;

use serde::Serialize;

use super::{ObjectSet, ObjectsError, Skipped};

/// One object of the manifest.
#[derive(Clone, Debug, Serialize)]
pub struct ManifestRow {
    /// Object name.
    pub name: String,
    /// Daily class, `egad`, or the source folder.
    pub class: String,
    /// Angle-deficit entropy of the base shape, bits.
    pub complexity_bits: f64,
    /// Complexity bin among the set's bins.
    pub complexity_bin: usize,
    /// Longest bounding-box side, m: the scale applied to the unit mesh file.
    pub scale_m: f64,
    /// Mass, kg.
    pub mass_kg: f64,
    /// Convex hulls of the collision compound.
    pub hull_count: usize,
    /// Triangles of the visual mesh.
    pub triangles: usize,
    /// Volume enclosed by the scaled visual mesh, m³.
    pub volume_m3: f64,
    /// Mesh file (unit size), relative to the manifest.
    pub mesh_file: String,
}

/// Everything the manifest records.
#[derive(Clone, Debug, Serialize)]
pub struct Manifest {
    /// Set kind (`"egad"`, `"daily"`, `"folder"`).
    pub set: String,
    /// One row per object.
    pub objects: Vec<ManifestRow>,
    /// Meshes or candidates left out.
    pub skipped_count: usize,
    /// Each of them with its reason.
    pub skipped: Vec<Skipped>,
}

impl Manifest {
    /// Rows for `set`; `mesh_file` names each base shape's file.
    pub fn new(set: &ObjectSet, mesh_file: impl Fn(&str) -> String) -> Self {
        let objects = set
            .objects
            .iter()
            .map(|o| ManifestRow {
                name: o.name.clone(),
                class: o.base.class.clone(),
                complexity_bits: o.base.complexity,
                complexity_bin: o.base.complexity_bin,
                scale_m: o.longest_side_m,
                mass_kg: o.mass_kg,
                hull_count: o.base.hulls.len(),
                triangles: o.base.mesh.triangles.len(),
                volume_m3: o.mesh_volume_m3(),
                mesh_file: mesh_file(&o.base.name),
            })
            .collect();
        Self {
            set: set.kind.name().to_string(),
            objects,
            skipped_count: set.skipped.len(),
            skipped: set.skipped.clone(),
        }
    }

    /// CSV text: a header, one row per object, then one `skipped` row per skipped mesh.
    pub fn to_csv(&self) -> String {
        let mut out = String::from(
            "name,class,complexity_bits,complexity_bin,scale_m,mass_kg,hull_count,triangles,volume_m3,mesh_file,skip_reason\n",
        );
        for r in &self.objects {
            out.push_str(&format!(
                "{},{},{:.4},{},{:.5},{:.5},{},{},{:.4e},{},\n",
                csv(&r.name),
                csv(&r.class),
                r.complexity_bits,
                r.complexity_bin,
                r.scale_m,
                r.mass_kg,
                r.hull_count,
                r.triangles,
                r.volume_m3,
                csv(&r.mesh_file)
            ));
        }
        for s in &self.skipped {
            out.push_str(&format!(
                "{},skipped,,,,,,,,,{}\n",
                csv(&s.name),
                csv(&s.reason)
            ));
        }
        out
    }

    /// Writes `manifest.json` and `manifest.csv` into `dir` (each atomically).
    pub fn write(&self, dir: &Path) -> Result<(), ObjectsError> {
        let json = serde_json::to_string_pretty(self).map_err(|e| ObjectsError::Io {
            what: "encoding manifest",
            path: dir.display().to_string(),
            source: std::io::Error::other(e),
        })?;
        write_atomic(&dir.join("manifest.json"), json.as_bytes())?;
        write_atomic(&dir.join("manifest.csv"), self.to_csv().as_bytes())
    }
}

fn csv(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

/// Writes a file atomically ([`inhand_core::atomic_file`]).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), ObjectsError> {
    let io = |source| ObjectsError::Io {
        what: "writing",
        path: path.display().to_string(),
        source,
    };
    inhand_core::atomic_file::write(path, bytes).map_err(io)
}
