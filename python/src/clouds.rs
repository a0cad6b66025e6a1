//! Voxel clouds from Python: the dicts `HandEnv.voxel_clouds()` returns (`coords`
//! `int32 [voxels × 3]`, `features` `float32 [voxels × 5]`, `voxel_m`), read back into the
//! [`VoxelCloud`]s a vision student acts on.

use inhand_core::geometry::cloud::{VoxelCloud, VOXEL_FEATURES};
use numpy::{PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use crate::value_error;

/// One cloud per row from `clouds` (a list of `rows` dicts). `voxel_m`, when known, is the voxel
/// edge the policy was trained at: a cloud of another size is refused, since the network's
/// kernels are sized in voxels.
pub(crate) fn read_clouds(
    clouds: &Bound<'_, PyList>,
    rows: usize,
    voxel_m: Option<f64>,
) -> PyResult<Vec<VoxelCloud>> {
    if clouds.len() != rows {
        return Err(value_error(anyhow::anyhow!(
            "clouds has {} entries, obs has {rows} rows",
            clouds.len()
        )));
    }
    clouds
        .iter()
        .enumerate()
        .map(|(i, item)| {
            let dict = item.cast::<PyDict>().map_err(|_| {
                value_error(anyhow::anyhow!(
                    "clouds[{i}] is not a dict (expected what voxel_clouds() returns)"
                ))
            })?;
            read_cloud(dict, voxel_m).map_err(|e| value_error(anyhow::anyhow!("clouds[{i}]: {e}")))
        })
        .collect()
}

fn read_cloud(dict: &Bound<'_, PyDict>, voxel_m: Option<f64>) -> anyhow::Result<VoxelCloud> {
    let item = |key: &str| {
        dict.get_item(key)
            .ok()
            .flatten()
            .ok_or_else(|| anyhow::anyhow!("no `{key}`"))
    };
    let coords: PyReadonlyArray2<'_, i32> = item("coords")?
        .extract()
        .map_err(|_| anyhow::anyhow!("`coords` must be an int32 array [voxels × 3]"))?;
    let features: PyReadonlyArray2<'_, f32> = item("features")?.extract().map_err(|_| {
        anyhow::anyhow!("`features` must be a float32 array [voxels × {VOXEL_FEATURES}]")
    })?;
    let cloud_voxel_m: f64 = item("voxel_m")?
        .extract()
        .map_err(|_| anyhow::anyhow!("`voxel_m` must be a number"))?;
    let voxels = coords.shape()[0];
    if coords.shape()[1] != 3 || features.shape() != [voxels, VOXEL_FEATURES] {
        anyhow::bail!(
            "coords {:?} and features {:?}: expected [voxels, 3] and [voxels, {VOXEL_FEATURES}]",
            coords.shape(),
            features.shape()
        );
    }
    if let Some(trained) = voxel_m {
        if (cloud_voxel_m - trained).abs() > 1e-9 * trained.max(1.0) {
            anyhow::bail!(
                "voxel_m {cloud_voxel_m} m, but the policy was trained on {trained} m voxels"
            );
        }
    }
    let coords: Vec<i32> = coords.as_array().iter().copied().collect();
    let features: Vec<f32> = features.as_array().iter().copied().collect();
    if let Some(k) = features.iter().position(|v| !v.is_finite()) {
        anyhow::bail!(
            "features has a non-finite value in row {}",
            k / VOXEL_FEATURES
        );
    }
    Ok(VoxelCloud {
        voxel_m: cloud_voxel_m,
        coords: coords.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect(),
        features,
        counts: vec![1; voxels],
    })
}
