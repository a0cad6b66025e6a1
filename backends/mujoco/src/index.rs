//! Maps between the scene's canonical orders and MuJoCo's compiled ids and addresses.
//!
//! MuJoCo numbers bodies in depth-first order of the XML tree, which need not be the scene's
//! body order, so every object is looked up by its (unique) name once at construction.

use inhand_core::{ModelLayout, Scene, SceneError};
use mujoco_rs::prelude::{MjModel, MjtObjBase};

/// Ids and addresses of every scene object in the compiled model.
#[derive(Clone, Debug)]
pub struct IndexMap {
    /// Per canonical joint: MuJoCo joint id, qpos address, dof address.
    pub joint_id: Vec<usize>,
    pub joint_qpos: Vec<usize>,
    pub joint_dof: Vec<usize>,
    /// Per free body (layout order): qpos address (7 values), dof address (6 values).
    pub free_qpos: Vec<usize>,
    pub free_dof: Vec<usize>,
    /// Per ball joint (layout order): qpos address (4 values, `[w x y z]`), dof address (3).
    pub ball_qpos: Vec<usize>,
    pub ball_dof: Vec<usize>,
    /// Per scene body: MuJoCo body id.
    pub body_id: Vec<usize>,
    /// Per global geom: MuJoCo geom id.
    pub geom_id: Vec<usize>,
    /// Per MuJoCo geom id: global geom index.
    pub geom_of_mj: Vec<usize>,
    /// Per site: MuJoCo site id.
    pub site_id: Vec<usize>,
    /// Per actuator: MuJoCo actuator id.
    pub actuator_id: Vec<usize>,
    /// Per joint coupling: MuJoCo tendon id.
    pub tendon_id: Vec<usize>,
}

fn lookup(
    model: &MjModel,
    kind: MjtObjBase,
    what: &'static str,
    name: &str,
) -> Result<usize, SceneError> {
    model
        .name_to_id(kind, name)
        .ok_or_else(|| SceneError::Unsupported {
            backend: "mujoco",
            reason: format!("compiled model lacks {what} `{name}`"),
        })
}

impl IndexMap {
    pub fn new(scene: &Scene, layout: &ModelLayout, model: &MjModel) -> Result<Self, SceneError> {
        let ids = |kind, what, names: &[String]| -> Result<Vec<usize>, SceneError> {
            names.iter().map(|n| lookup(model, kind, what, n)).collect()
        };
        let joint_id = ids(MjtObjBase::mjOBJ_JOINT, "joint", &layout.joint_names)?;
        let qpos_adr = model.jnt_qposadr();
        let dof_adr = model.jnt_dofadr();
        let joint_qpos = joint_id.iter().map(|&j| qpos_adr[j] as usize).collect();
        let joint_dof = joint_id.iter().map(|&j| dof_adr[j] as usize).collect();

        let mut free_qpos = Vec::new();
        let mut free_dof = Vec::new();
        for &b in &layout.free_bodies {
            let name = match &scene.bodies[b].joint {
                inhand_core::scene::Joint::Free(f) => &f.name,
                _ => unreachable!("layout.free_bodies only lists free bodies"),
            };
            let j = lookup(model, MjtObjBase::mjOBJ_JOINT, "free joint", name)?;
            free_qpos.push(qpos_adr[j] as usize);
            free_dof.push(dof_adr[j] as usize);
        }

        let ball_id = ids(
            MjtObjBase::mjOBJ_JOINT,
            "ball joint",
            &layout.ball_joint_names,
        )?;
        let ball_qpos = ball_id.iter().map(|&j| qpos_adr[j] as usize).collect();
        let ball_dof = ball_id.iter().map(|&j| dof_adr[j] as usize).collect();

        let body_id = ids(MjtObjBase::mjOBJ_BODY, "body", &layout.body_names)?;
        let geom_id = ids(MjtObjBase::mjOBJ_GEOM, "geom", &layout.geom_names)?;
        let ngeom = model.ffi().ngeom as usize;
        if ngeom != geom_id.len() {
            return Err(SceneError::Unsupported {
                backend: "mujoco",
                reason: format!("model has {ngeom} geoms, scene {}", geom_id.len()),
            });
        }
        let mut geom_of_mj = vec![0; ngeom];
        for (ours, &mj) in geom_id.iter().enumerate() {
            geom_of_mj[mj] = ours;
        }
        let site_id = ids(MjtObjBase::mjOBJ_SITE, "site", &layout.site_names)?;
        let actuator_id = ids(
            MjtObjBase::mjOBJ_ACTUATOR,
            "actuator",
            &layout.actuator_names,
        )?;
        let tendon_id = ids(MjtObjBase::mjOBJ_TENDON, "tendon", &layout.coupling_names)?;
        Ok(Self {
            tendon_id,
            joint_id,
            joint_qpos,
            joint_dof,
            free_qpos,
            free_dof,
            ball_qpos,
            ball_dof,
            body_id,
            geom_id,
            geom_of_mj,
            site_id,
            actuator_id,
        })
    }
}
