//! Geometry: triangle meshes, surface sampling, Chamfer distance.
