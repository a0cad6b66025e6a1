//! `inhand._native.export_scene` and `compare_engines`: the CLI's `export` and `compare` for a
//! built-in scene or a user's URDF/MJCF robot ([`inhand::scenes`], [`inhand::compare`]).

use std::path::{Path, PathBuf};

use anyhow::bail;
use inhand::assets::urdf::{gains_from_json, read_gains_file};
use inhand::compare::compare_engines as compare;
use inhand::core::comparison::CompareSettings;
use inhand::scenes::{export_scene as export, BuiltinScene, ExportFormat, SceneSource};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use crate::{guard, runtime_error, value_error};

/// The scene the keyword arguments name: `urdf` or `mjcf` (a file), else the built-in
/// `scene`. Gains come from a JSON object's text or a gains file, URDF only.
fn source(
    scene: &str,
    urdf: Option<PathBuf>,
    mjcf: Option<PathBuf>,
    package_paths: Vec<PathBuf>,
    gains_json: Option<&str>,
    gains_file: Option<PathBuf>,
) -> anyhow::Result<SceneSource> {
    if urdf.is_some() && mjcf.is_some() {
        bail!("give urdf or mjcf, not both");
    }
    if gains_json.is_some() && gains_file.is_some() {
        bail!("give gains as a dict or as a file, not both");
    }
    if let Some(path) = urdf {
        let joint_gains = match (gains_json, gains_file) {
            (Some(text), _) => gains_from_json(text, Path::new("<gains>"))?,
            (None, Some(file)) => read_gains_file(&file)?,
            (None, None) => Default::default(),
        };
        return Ok(SceneSource::Urdf {
            path,
            package_paths,
            joint_gains,
        });
    }
    if gains_json.is_some() || gains_file.is_some() {
        bail!("gains only apply to a URDF robot (urdf=...)");
    }
    if let Some(path) = mjcf {
        return Ok(SceneSource::Mjcf {
            path,
            package_paths,
        });
    }
    if !package_paths.is_empty() {
        bail!("package_paths only apply to urdf=... or mjcf=...");
    }
    Ok(SceneSource::Builtin(BuiltinScene::from_name(scene)?))
}

/// Writes a scene as MJCF or URDF: returns the main file's text and, with `out`, also writes it
/// there with its side files (URDF convex hulls as OBJ) beside it.
#[pyfunction]
#[pyo3(signature = (format = "mjcf", scene = "up", urdf = None, mjcf = None, package_paths = Vec::new(), gains_json = None, gains_file = None, out = None))]
#[allow(clippy::too_many_arguments)]
pub fn export_scene(
    py: Python<'_>,
    format: &str,
    scene: &str,
    urdf: Option<PathBuf>,
    mjcf: Option<PathBuf>,
    package_paths: Vec<PathBuf>,
    gains_json: Option<&str>,
    gains_file: Option<PathBuf>,
    out: Option<PathBuf>,
) -> PyResult<String> {
    guard("export_scene", || {
        let format = ExportFormat::from_name(format).map_err(value_error)?;
        let source = source(scene, urdf, mjcf, package_paths, gains_json, gains_file)
            .map_err(value_error)?;
        py.detach(|| -> anyhow::Result<String> {
            let export = export(&source.build()?, format)?;
            match out {
                Some(path) => export.write(&path)?,
                None if !export.side_files.is_empty() => {
                    bail!("this scene has convex-hull meshes: give out=PATH so they can be written beside it")
                }
                None => {}
            }
            Ok(export.text)
        })
        .map_err(value_error)
    })
}

/// Runs a scene on both compiled engines under the scripted open/close sweep (the CLI's
/// `compare`); returns a dict with the per-joint and per-body deviations and the printed
/// table. `series_csv` also writes every step's values there.
#[pyfunction]
#[pyo3(signature = (scene = "up", urdf = None, mjcf = None, package_paths = Vec::new(), gains_json = None, gains_file = None, seconds = 4.0, sweep_period_s = 2.0, closure = 0.6, series_csv = None))]
#[allow(clippy::too_many_arguments)]
pub fn compare_engines<'py>(
    py: Python<'py>,
    scene: &str,
    urdf: Option<PathBuf>,
    mjcf: Option<PathBuf>,
    package_paths: Vec<PathBuf>,
    gains_json: Option<&str>,
    gains_file: Option<PathBuf>,
    seconds: f64,
    sweep_period_s: f64,
    closure: f64,
    series_csv: Option<PathBuf>,
) -> PyResult<Bound<'py, PyDict>> {
    guard("compare_engines", || {
        let source = source(scene, urdf, mjcf, package_paths, gains_json, gains_file)
            .map_err(value_error)?;
        let settings = CompareSettings {
            seconds,
            sweep_period_s,
            closure,
        };
        settings.check().map_err(value_error)?;
        let compiled = inhand::backends::compiled_backends();
        if compiled.len() < 2 {
            return Err(value_error(anyhow::anyhow!(
                "compare_engines needs two backends, but only {compiled:?} is compiled in: build the package with the `mujoco` feature"
            )));
        }
        let scene = py.detach(|| source.build()).map_err(value_error)?;
        // The engines failing mid-run (an instability) is a runtime error, not the caller's.
        let report = py
            .detach(|| -> anyhow::Result<_> {
                let mut file = match &series_csv {
                    Some(path) => Some(std::io::BufWriter::new(std::fs::File::create(path)?)),
                    None => None,
                };
                compare(
                    &scene,
                    &settings,
                    file.as_mut().map(|f| f as &mut dyn std::io::Write),
                )
            })
            .map_err(runtime_error)?;
        let out = PyDict::new(py);
        out.set_item("backends", report.backends.to_vec())?;
        out.set_item("scene", &report.scene_name)?;
        out.set_item("control_steps", report.control_steps)?;
        out.set_item("seconds", report.seconds)?;
        let joints = PyList::empty(py);
        for j in &report.joints {
            let d = PyDict::new(py);
            d.set_item("name", &j.name)?;
            d.set_item("unit", j.unit)?;
            d.set_item("max", j.max)?;
            d.set_item("rms", j.rms)?;
            d.set_item("servo_kp", j.servo_kp)?;
            d.set_item("servo_kd", j.servo_kd)?;
            joints.append(d)?;
        }
        out.set_item("joints", joints)?;
        let bodies = PyList::empty(py);
        for b in &report.bodies {
            let d = PyDict::new(py);
            d.set_item("name", &b.name)?;
            d.set_item("max_position_m", b.max_position_m)?;
            d.set_item("rms_position_m", b.rms_position_m)?;
            d.set_item("max_rotation_rad", b.max_rotation_rad)?;
            bodies.append(d)?;
        }
        out.set_item("bodies", bodies)?;
        out.set_item("table", report.to_string())?;
        Ok(out)
    })
}
