//! Finding the mesh files a URDF names, and the loader the CLI hands the importer.
//!
//! A `<mesh filename="…">` is resolved as follows (the first file that exists wins):
//! - `package://PKG/REST`: in every directory `D` of, in order,
//!   [`UrdfImportOptions::package_paths`], then the URDF's directory
//!   ([`UrdfImportOptions::mesh_root`]) and its parent and grandparent: `D/PKG/REST`, and
//!   `D/REST` when `D` itself is named `PKG` (a package directory given directly). The URDF's
//!   ancestors cover the usual `PKG/urdf/robot.urdf` + `PKG/meshes/…` layout without flags.
//! - `file://PATH` and plain paths: an absolute path as it is; a relative one against the
//!   URDF's directory, then against each package path.
//!
//! A mesh found nowhere is [`UrdfError::MeshNotFound`], naming the URI and every directory
//! searched. Only when there is no directory to search at all (URDF text imported without
//! `mesh_root` or package paths) is the name handed to the loader as written, relative to the
//! working directory.

use std::path::{Path, PathBuf};

use glam::DVec3;
use inhand_core::scene::ConvexMesh;

/// How many ancestors of the URDF's directory are searched for `package://` URIs.
const URDF_ANCESTORS_SEARCHED: usize = 2;

/// The file a URDF mesh URI refers to, or the directories searched in vain (empty for a
/// missing absolute path). See the module docs for the rules.
pub fn resolve_mesh(
    uri: &str,
    mesh_root: Option<&Path>,
    package_paths: &[PathBuf],
) -> Result<PathBuf, Vec<PathBuf>> {
    if let Some(rest) = uri.strip_prefix("package://") {
        let (package, relative) = rest.split_once('/').unwrap_or((rest, ""));
        let mut dirs: Vec<PathBuf> = package_paths.to_vec();
        if let Some(root) = mesh_root {
            dirs.extend(
                root.ancestors()
                    .take(URDF_ANCESTORS_SEARCHED + 1)
                    .filter(|d| !d.as_os_str().is_empty())
                    .map(Path::to_path_buf),
            );
        }
        dedup_in_order(&mut dirs);
        if dirs.is_empty() {
            return Ok(PathBuf::from(rest));
        }
        if package.is_empty() || relative.is_empty() {
            return Err(dirs);
        }
        for dir in &dirs {
            let mut candidates = vec![dir.join(package).join(relative)];
            if dir.file_name().is_some_and(|n| n == package) {
                candidates.push(dir.join(relative));
            }
            if let Some(found) = candidates.into_iter().find(|c| c.is_file()) {
                return Ok(found);
            }
        }
        return Err(dirs);
    }
    let path = PathBuf::from(uri.strip_prefix("file://").unwrap_or(uri));
    if path.is_absolute() {
        return if path.is_file() {
            Ok(path)
        } else {
            Err(Vec::new())
        };
    }
    let mut dirs: Vec<PathBuf> = mesh_root.map(Path::to_path_buf).into_iter().collect();
    dirs.extend(package_paths.iter().cloned());
    dedup_in_order(&mut dirs);
    if dirs.is_empty() {
        return Ok(path);
    }
    dirs.iter()
        .map(|d| d.join(&path))
        .find(|c| c.is_file())
        .ok_or(dirs)
}

fn dedup_in_order(dirs: &mut Vec<PathBuf>) {
    let mut seen = std::collections::HashSet::new();
    dirs.retain(|d| seen.insert(d.clone()));
}

/// Mesh geometry referenced by a URDF (OBJ or STL), scaled per axis by `scale` and decomposed
/// into convex pieces by V-HACD: the loader `inhand compare|export|bench --urdf` uses.
pub fn load_mesh_hulls(path: &Path, scale: DVec3) -> Result<Vec<ConvexMesh>, String> {
    use crate::objects::{decompose, mesh_io};
    let mut mesh = mesh_io::read_mesh(path).map_err(|e| e.to_string())?;
    for v in &mut mesh.vertices_m {
        *v *= scale;
    }
    decompose::decompose(&mesh, &decompose::DecompositionParams::default())
}
