//! User mesh folders: every `.obj` / `.stl` below a directory, one object per mesh, with the
//! YCB layout (`<object>/<scan kind>/textured.obj`) collapsed to one mesh per object.

use std::path::{Path, PathBuf};

use super::ObjectsError;

/// Scan variants in a YCB object folder, best first (the paper used the Google 16k scans).
const YCB_PREFERENCE: [&str; 5] = ["google_16k", "google_64k", "google_512k", "tsdf", "poisson"];

/// A mesh file found in a folder and the object name it stands for.
#[derive(Clone, Debug, PartialEq)]
pub struct FoundMesh {
    pub name: String,
    /// First directory level under the root (the YCB object folder), or `""`.
    pub group: String,
    pub path: PathBuf,
}

fn is_mesh(path: &Path) -> bool {
    path.extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("obj") || e.eq_ignore_ascii_case("stl"))
}

fn walk(dir: &Path, out: &mut Vec<PathBuf>, depth: usize) -> Result<(), ObjectsError> {
    let io = |source| ObjectsError::Io {
        what: "listing",
        path: dir.display().to_string(),
        source,
    };
    let mut entries: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(io)?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .collect();
    entries.sort();
    for path in entries {
        if path.is_dir() {
            // Deep trees are unusual for mesh sets; bound the walk against link loops.
            if depth < 6 {
                walk(&path, out, depth + 1)?;
            }
        } else if is_mesh(&path) {
            out.push(path);
        }
    }
    Ok(())
}

/// Lists the meshes of `root`, sorted, one per object: files directly in `root` are objects
/// named by their stem; inside a sub-folder holding several meshes (a YCB object), the
/// preferred scan is chosen and the object is named after the sub-folder.
pub fn find_meshes(root: &Path) -> Result<Vec<FoundMesh>, ObjectsError> {
    if !root.is_dir() {
        return Err(ObjectsError::Io {
            what: "opening folder",
            path: root.display().to_string(),
            source: std::io::Error::new(std::io::ErrorKind::NotFound, "not a directory"),
        });
    }
    let mut files = Vec::new();
    walk(root, &mut files, 0)?;
    let mut found: Vec<FoundMesh> = Vec::new();
    let group_of = |p: &Path| -> String {
        let rel = p.strip_prefix(root).unwrap_or(p);
        let parts: Vec<_> = rel.components().collect();
        if parts.len() > 1 {
            parts[0].as_os_str().to_string_lossy().into_owned()
        } else {
            String::new()
        }
    };
    let stem = |p: &Path| {
        p.file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default()
    };
    let mut groups: std::collections::BTreeMap<String, Vec<PathBuf>> = Default::default();
    for f in files {
        groups.entry(group_of(&f)).or_default().push(f);
    }
    for (group, paths) in groups {
        if group.is_empty() || paths.len() == 1 {
            for p in paths {
                let name = if group.is_empty() {
                    stem(&p)
                } else {
                    group.clone()
                };
                found.push(FoundMesh {
                    name,
                    group: group.clone(),
                    path: p,
                });
            }
            continue;
        }
        let rank = |p: &PathBuf| {
            let s = p.to_string_lossy();
            let scan = YCB_PREFERENCE
                .iter()
                .position(|k| s.contains(k))
                .unwrap_or(YCB_PREFERENCE.len());
            // Within a scan, textured.obj is the YCB main mesh.
            (scan, !s.ends_with("textured.obj"), p.clone())
        };
        let ycb_like = paths.iter().any(|p| {
            let s = p.to_string_lossy();
            YCB_PREFERENCE.iter().any(|k| s.contains(k))
        });
        if ycb_like {
            if let Some(best) = paths.iter().min_by_key(|p| rank(p)) {
                found.push(FoundMesh {
                    name: group.clone(),
                    group: group.clone(),
                    path: best.clone(),
                });
            }
        } else {
            // A plain sub-folder of meshes (e.g. an EGAD split): every mesh is an object.
            for p in paths {
                found.push(FoundMesh {
                    name: format!("{group}_{}", stem(&p)),
                    group: group.clone(),
                    path: p,
                });
            }
        }
    }
    Ok(found)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ycb_layout_gives_one_mesh_per_object() {
        let root = std::env::temp_dir().join(format!("inhand-folder-test-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&root);
        for rel in [
            "002_master_chef_can/google_16k/textured.obj",
            "002_master_chef_can/poisson/textured.obj",
            "003_cracker_box/tsdf/textured.obj",
            "egad/A0.obj",
            "egad/B1.stl",
            "loose.stl",
            "notes.txt",
        ] {
            let p = root.join(rel);
            std::fs::create_dir_all(p.parent().unwrap()).unwrap();
            std::fs::write(&p, "").unwrap();
        }
        let found = find_meshes(&root).unwrap();
        let names: Vec<&str> = found.iter().map(|f| f.name.as_str()).collect();
        assert_eq!(
            names,
            [
                "loose",
                "002_master_chef_can",
                "003_cracker_box",
                "egad_A0",
                "egad_B1"
            ]
        );
        assert!(found[1].path.ends_with("google_16k/textured.obj"));
        assert!(find_meshes(&root.join("missing")).is_err());
        std::fs::remove_dir_all(&root).unwrap();
    }
}
