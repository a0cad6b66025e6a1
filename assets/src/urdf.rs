//! URDF import into a scene and URDF export of a scene.
