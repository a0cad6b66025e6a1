//! Geometry: triangle meshes, surface sampling, Chamfer distance, RGBD cameras and point
//! clouds.

pub mod camera;
pub mod chamfer;
pub mod cloud;
pub mod mesh;
pub mod sampling;

pub use chamfer::{chamfer_distance, chamfer_distance_raw, normalize_to_unit_sphere};
pub use mesh::{MeshError, TriMesh};
pub use sampling::sample_surface_points;
