//! `<include file="…"/>`, as MuJoCo reads it: the included file is a `<mujoco>` document whose
//! children take the place of the element, at any depth of the tree; its path is relative to
//! the main model's directory (also for includes inside included files), and a file included
//! twice is an error, which also rules out cycles.

use std::collections::HashSet;
use std::path::{Path, PathBuf};

use super::xml::{self, Element};
use super::MjcfError;

/// Replaces every `<include>` of the tree by the children of the file it names.
pub(super) fn expand(root: &mut Element, model_dir: Option<&Path>) -> Result<(), MjcfError> {
    let mut seen = HashSet::new();
    expand_children(root, model_dir, &mut seen)
}

fn expand_children(
    element: &mut Element,
    model_dir: Option<&Path>,
    seen: &mut HashSet<PathBuf>,
) -> Result<(), MjcfError> {
    let mut expanded = Vec::with_capacity(element.children.len());
    for mut child in std::mem::take(&mut element.children) {
        if child.name != "include" {
            expand_children(&mut child, model_dir, seen)?;
            expanded.push(child);
            continue;
        }
        let path = included_path(&child, model_dir)?;
        let canonical = path.canonicalize().map_err(|source| MjcfError::Io {
            path: path.clone(),
            source,
        })?;
        if !seen.insert(canonical) {
            return Err(MjcfError::Structure {
                line: child.line,
                message: format!(
                    "{} is included more than once (MuJoCo allows each file once)",
                    path.display()
                ),
            });
        }
        let in_file = |source: MjcfError| MjcfError::Included {
            file: path.clone(),
            source: Box::new(source),
        };
        let text = std::fs::read_to_string(&path).map_err(|source| MjcfError::Io {
            path: path.clone(),
            source,
        })?;
        let mut included = xml::parse(&text).map_err(in_file)?;
        if included.name != "mujoco" {
            return Err(in_file(MjcfError::Structure {
                line: included.line,
                message: format!("the root element is <{}>, not <mujoco>", included.name),
            }));
        }
        expand_children(&mut included, model_dir, seen).map_err(in_file)?;
        expanded.extend(included.children);
    }
    element.children = expanded;
    Ok(())
}

fn included_path(include: &Element, model_dir: Option<&Path>) -> Result<PathBuf, MjcfError> {
    let attrs = xml::Attrs::new(include, None);
    let file = attrs
        .str("file")
        .ok_or_else(|| MjcfError::Structure {
            line: include.line,
            message: "<include> without a `file` attribute".into(),
        })?
        .to_string();
    attrs.finish(&[])?;
    if !include.children.is_empty() {
        return Err(MjcfError::Structure {
            line: include.line,
            message: "<include> has child elements".into(),
        });
    }
    let file = Path::new(&file);
    if file.is_absolute() {
        return Ok(file.to_path_buf());
    }
    let dir = model_dir.ok_or_else(|| MjcfError::Structure {
        line: include.line,
        message: format!(
            "<include file=\"{}\"> is relative to the model's directory, which is unknown here \
             (read the model with scene_from_mjcf_file, or set MjcfImportOptions::model_dir)",
            file.display()
        ),
    })?;
    Ok(dir.join(file))
}
