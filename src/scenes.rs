//! Where a scene comes from and how it is written out, shared by every front end (the CLI's
//! `export`, `compare` and `bench`, the Python package): the built-in hand scenes, a user's
//! robot as URDF or MJCF, and MJCF/URDF export.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context};
use inhand_assets::scenes::{hand_scene, HandSceneConfig, ObjectSpec};
use inhand_assets::shadow_hand::HandMount;
use inhand_assets::urdf::{
    load_mesh_hulls, scene_from_urdf_file, scene_to_urdf, JointGains, UrdfImportOptions,
};
use inhand_assets::{scene_from_mjcf_file, MjcfImportOptions};
use inhand_core::glam::DVec3;
use inhand_core::math::Pose;
use inhand_core::Scene;

/// The built-in scenes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum BuiltinScene {
    /// Palm up, a 5 cm cube above the palm.
    Up,
    /// Palm down over a table, a cube between hand and table.
    DownTable,
    /// Palm down, no table, a cube under the palm.
    DownAir,
    /// The palm-up hand alone.
    Hand,
}

impl BuiltinScene {
    /// Every built-in scene with its name, in the CLI's order.
    pub const ALL: [(&'static str, BuiltinScene); 4] = [
        ("up", BuiltinScene::Up),
        ("down-table", BuiltinScene::DownTable),
        ("down-air", BuiltinScene::DownAir),
        ("hand", BuiltinScene::Hand),
    ];

    /// The scene of `name` (`up`, `down-table`, `down-air`, `hand`); an error lists them.
    pub fn from_name(name: &str) -> anyhow::Result<Self> {
        Self::ALL
            .iter()
            .find(|(n, _)| *n == name)
            .map(|(_, s)| *s)
            .with_context(|| {
                let names: Vec<_> = Self::ALL.iter().map(|(n, _)| *n).collect();
                format!("unknown scene `{name}`; the built-in scenes are {names:?}")
            })
    }

    /// The hand-scene configuration of this scene.
    pub fn config(self) -> HandSceneConfig {
        let mut config = HandSceneConfig::palm_up_with_cube();
        match self {
            BuiltinScene::Up => {}
            BuiltinScene::Hand => config.object = None,
            BuiltinScene::DownTable | BuiltinScene::DownAir => {
                config.hand.mount = HandMount::PalmDown;
                config.table = matches!(self, BuiltinScene::DownTable);
                config.object = Some(ObjectSpec::cube(
                    0.05,
                    0.1,
                    Pose::from_position(DVec3::new(0.075, 0.0, -0.06)),
                ));
            }
        }
        config
    }

    /// The scene itself.
    pub fn scene(self) -> Scene {
        hand_scene(&self.config())
    }
}

/// A scene to build: a built-in one, or a user's robot.
#[derive(Clone, Debug)]
pub enum SceneSource {
    /// One of the built-in hand scenes.
    Builtin(BuiltinScene),
    /// A URDF robot (fixed base at the origin, or the URDF's own `world` link; a position servo
    /// per revolute or prismatic joint, gains derived from the joint's inertia unless given).
    Urdf {
        /// The URDF file.
        path: PathBuf,
        /// Searched for `package://PKG/...` meshes and, after the URDF's directory, for
        /// relative mesh paths, in this order.
        package_paths: Vec<PathBuf>,
        /// Per-joint servo gains (see [`inhand_assets::urdf::read_gains_file`]).
        joint_gains: JointGains,
    },
    /// An MJCF (MuJoCo XML) robot; meshes relative to its `meshdir`, then the package paths.
    Mjcf {
        /// The MJCF file.
        path: PathBuf,
        /// Further directories searched for mesh files.
        package_paths: Vec<PathBuf>,
    },
}

impl SceneSource {
    /// Builds the scene; mesh geometry of a user's robot is decomposed into convex pieces by
    /// V-HACD ([`load_mesh_hulls`]). Errors name the file.
    pub fn build(&self) -> anyhow::Result<Scene> {
        match self {
            SceneSource::Builtin(scene) => Ok(scene.scene()),
            SceneSource::Urdf {
                path,
                package_paths,
                joint_gains,
            } => {
                check_package_paths(package_paths)?;
                let options = UrdfImportOptions {
                    package_paths: package_paths.clone(),
                    joint_gains: joint_gains.clone(),
                    ..UrdfImportOptions::default()
                };
                scene_from_urdf_file(path, &options, Some(&load_mesh_hulls))
                    .with_context(|| format!("importing {}", path.display()))
            }
            SceneSource::Mjcf {
                path,
                package_paths,
            } => {
                check_package_paths(package_paths)?;
                let options = MjcfImportOptions {
                    package_paths: package_paths.clone(),
                    ..MjcfImportOptions::default()
                };
                scene_from_mjcf_file(path, &options, Some(&load_mesh_hulls))
                    .with_context(|| format!("importing {}", path.display()))
            }
        }
    }
}

fn check_package_paths(package_paths: &[PathBuf]) -> anyhow::Result<()> {
    for dir in package_paths {
        if !dir.is_dir() {
            bail!("package path {}: not a directory", dir.display());
        }
    }
    Ok(())
}

/// A file format a scene is written in.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum ExportFormat {
    /// MuJoCo XML: every body, joint, servo, tendon coupling and physics option.
    Mjcf,
    /// URDF (servo gains, armature and physics options have no place in it); convex hulls
    /// are written as OBJ files beside it.
    Urdf,
}

impl ExportFormat {
    /// `mjcf` or `urdf`; an error lists them.
    pub fn from_name(name: &str) -> anyhow::Result<Self> {
        match name {
            "mjcf" => Ok(ExportFormat::Mjcf),
            "urdf" => Ok(ExportFormat::Urdf),
            other => bail!("unknown export format `{other}`; the formats are [\"mjcf\", \"urdf\"]"),
        }
    }
}

/// A scene written out: the main file's text and the files it references.
#[derive(Clone, Debug)]
pub struct SceneExport {
    /// Text of the main file (URDF or MJCF).
    pub text: String,
    /// `(path relative to the main file's directory, contents)`: URDF convex hulls as OBJ.
    pub side_files: Vec<(String, String)>,
}

/// Writes `scene` in `format`.
pub fn export_scene(scene: &Scene, format: ExportFormat) -> anyhow::Result<SceneExport> {
    Ok(match format {
        ExportFormat::Mjcf => SceneExport {
            text: inhand_assets::mjcf::scene_to_mjcf(scene)?,
            side_files: Vec::new(),
        },
        ExportFormat::Urdf => {
            let export = scene_to_urdf(scene)?;
            SceneExport {
                text: export.urdf,
                side_files: export.meshes,
            }
        }
    })
}

impl SceneExport {
    /// Writes the main file to `path` and the side files beside it (directories created),
    /// each atomically: on error the previous main file is untouched.
    pub fn write(&self, path: &Path) -> anyhow::Result<()> {
        let dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
        for (relative, contents) in &self.side_files {
            let file = dir.join(relative);
            if let Some(parent) = file.parent() {
                std::fs::create_dir_all(parent)
                    .with_context(|| format!("creating {}", parent.display()))?;
            }
            inhand_core::atomic_file::write(&file, contents.as_bytes())
                .with_context(|| format!("writing {}", file.display()))?;
        }
        inhand_core::atomic_file::write(path, self.text.as_bytes())
            .with_context(|| format!("writing {}", path.display()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn builtin_scenes_are_found_by_name_and_unknown_names_list_them() {
        for (name, scene) in BuiltinScene::ALL {
            assert_eq!(BuiltinScene::from_name(name).unwrap(), scene);
        }
        let err = BuiltinScene::from_name("sideways").unwrap_err().to_string();
        assert!(
            err.contains("sideways") && err.contains("down-table"),
            "{err}"
        );
        assert!(ExportFormat::from_name("sdf")
            .unwrap_err()
            .to_string()
            .contains("urdf"));
    }

    #[test]
    fn the_down_scenes_differ_only_by_the_table() {
        let table = BuiltinScene::DownTable.config();
        let air = BuiltinScene::DownAir.config();
        assert!(table.table && !air.table);
        assert!(BuiltinScene::Hand.config().object.is_none());
    }
}
