//! User mesh folders: every `.obj` / `.stl` below a directory, one object per mesh, with the
//! YCB layout (`<object>/<scan kind>/textured.obj`) collapsed to one mesh per object.
//!
//! The walk stays inside the folder: a directory symlink is followed only when its target lies
//! inside the folder and has not been listed yet (so link loops and links to an ancestor are
//! skipped with a warning), and it stops [`MAX_DEPTH`] levels down (with a warning). Object
//! names are unique: meshes whose names clash (`a.obj` and `a.stl`) get their extension, and
//! if needed a number, appended, with a warning.

use std::collections::{BTreeMap, HashMap, HashSet};
use std::path::{Path, PathBuf};

use super::ObjectsError;

/// Scan variants in a YCB object folder, best first (the paper used the Google 16k scans).
const YCB_PREFERENCE: [&str; 5] = ["google_16k", "google_64k", "google_512k", "tsdf", "poisson"];

/// A mesh file found in a folder and the object name it stands for.
#[derive(Clone, Debug, PartialEq)]
pub struct FoundMesh {
    /// Object name derived from the path.
    pub name: String,
    /// First directory level under the root (the YCB object folder), or `""`.
    pub group: String,
    /// The mesh file.
    pub path: PathBuf,
}

fn is_mesh(path: &Path) -> bool {
    path.extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("obj") || e.eq_ignore_ascii_case("stl"))
}

/// Directory levels below the root that are searched (mesh sets are shallow: YCB uses 2).
pub const MAX_DEPTH: usize = 6;

/// The directory walk: the canonical root and every canonical directory listed so far.
struct Walk {
    root: PathBuf,
    visited: HashSet<PathBuf>,
}

impl Walk {
    fn dir(
        &mut self,
        dir: &Path,
        out: &mut Vec<PathBuf>,
        depth: usize,
    ) -> Result<(), ObjectsError> {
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
            if !path.is_dir() {
                if is_mesh(&path) {
                    out.push(path);
                }
                continue;
            }
            let Ok(canonical) = path.canonicalize() else {
                log::warn!("not searching {}: cannot resolve it", path.display());
                continue;
            };
            if !canonical.starts_with(&self.root) {
                log::warn!(
                    "not following {}: it links to {}, outside the folder",
                    path.display(),
                    canonical.display()
                );
                continue;
            }
            if !self.visited.insert(canonical.clone()) {
                log::warn!(
                    "not following {}: it links to {}, which is already searched (a link loop?)",
                    path.display(),
                    canonical.display()
                );
                continue;
            }
            if depth + 1 > MAX_DEPTH {
                log::warn!(
                    "not searching {}: more than {MAX_DEPTH} levels below the folder",
                    path.display()
                );
                continue;
            }
            self.dir(&path, out, depth + 1)?;
        }
        Ok(())
    }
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
    let canonical_root = root.canonicalize().map_err(|source| ObjectsError::Io {
        what: "opening folder",
        path: root.display().to_string(),
        source,
    })?;
    let mut walk = Walk {
        visited: HashSet::from([canonical_root.clone()]),
        root: canonical_root,
    };
    let mut files = Vec::new();
    walk.dir(root, &mut files, 0)?;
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
    let mut groups: BTreeMap<String, Vec<PathBuf>> = Default::default();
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
    make_names_unique(&mut found);
    Ok(found)
}

/// Renames meshes that share an object name: each gets `_<extension>` appended (`a.obj` →
/// `a_obj`, `a.stl` → `a_stl`), then `_2`, `_3`, … while that is still taken. Logs a warning
/// per clash. Names that are already unique are kept.
fn make_names_unique(found: &mut [FoundMesh]) {
    let mut count: HashMap<String, usize> = HashMap::new();
    for f in found.iter() {
        *count.entry(f.name.clone()).or_default() += 1;
    }
    let mut taken: HashSet<String> = count.keys().cloned().collect();
    let mut renamed: BTreeMap<String, Vec<String>> = BTreeMap::new();
    for f in found.iter_mut() {
        if count[&f.name] < 2 {
            continue;
        }
        let ext = f
            .path
            .extension()
            .map(|e| e.to_string_lossy().to_ascii_lowercase())
            .unwrap_or_default();
        let base = format!("{}_{ext}", f.name);
        let mut name = base.clone();
        let mut k = 2;
        while !taken.insert(name.clone()) {
            name = format!("{base}_{k}");
            k += 1;
        }
        renamed
            .entry(f.name.clone())
            .or_default()
            .push(format!("{} -> `{name}`", f.path.display()));
        f.name = name;
    }
    for (name, list) in renamed {
        log::warn!(
            "{} meshes share the object name `{name}`; renamed: {}",
            list.len(),
            list.join(", ")
        );
    }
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

    #[test]
    fn clashing_object_names_are_made_unique() {
        let root = std::env::temp_dir().join(format!("inhand-folder-clash-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&root);
        std::fs::create_dir_all(&root).unwrap();
        for f in ["a.obj", "a.OBJ", "a.stl", "a_obj.obj", "b.stl"] {
            std::fs::write(root.join(f), "").unwrap();
        }
        let found = find_meshes(&root).unwrap();
        let pairs: Vec<(&str, String)> = found
            .iter()
            .map(|f| {
                let file = f.path.file_name().unwrap().to_string_lossy().into_owned();
                (f.name.as_str(), file)
            })
            .collect();
        let want = [
            ("a_obj_2", "a.OBJ"),
            ("a_obj_3", "a.obj"),
            ("a_stl", "a.stl"),
            ("a_obj", "a_obj.obj"),
            ("b", "b.stl"),
        ];
        assert_eq!(
            pairs,
            want.map(|(n, f)| (n, f.to_string())),
            "names must be unique and keep the unclashed ones"
        );
        std::fs::remove_dir_all(&root).unwrap();
    }
}
