//! Assets for inhand: the Shadow Hand built from published figures, scene builders for the
//! tasks (object, table), URDF import and MJCF/URDF export.
//!
//! # Example
//!
//! ```
//! use inhand_assets::{shadow_hand_scene, HandOptions};
//! use inhand_core::ModelLayout;
//!
//! let scene = shadow_hand_scene(&HandOptions::default());
//! scene.validate()?;
//! let layout = ModelLayout::new(&scene);
//! assert_eq!(layout.num_joints(), 24);
//! assert_eq!(layout.num_actuators(), 20);
//! # Ok::<(), inhand_core::SceneError>(())
//! ```

#![warn(missing_docs)]

pub mod mjcf;
pub mod objects;
pub mod scenes;
pub mod shadow_hand;
mod shadow_hand_figures;
pub mod urdf;

pub use mjcf::import::{scene_from_mjcf, scene_from_mjcf_file, MjcfError, MjcfImportOptions};
pub use shadow_hand::{shadow_hand_scene, HandMount, HandOptions};
