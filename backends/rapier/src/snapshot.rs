//! Whole-world snapshots: how exact restores work.
//!
//! Rapier's next step depends on more than body poses and velocities: the narrow phase keeps
//! contact manifolds with warm-start impulses and recycling reference poses, and the broad
//! phase and island manager keep orderings that decide the solver's constraint order. A restore
//! that only re-poses bodies therefore does not reproduce a run bit for bit.
//!
//! So `state()` serializes the whole `PhysicsWorld` (Rapier's own snapshot format, serde) into
//! `SimState::engine_cache`, and `set_state` deserializes it when it matches the state's
//! visible fields. Without a matching cache, `set_state` restores *cold*: a pristine clone of
//! the freshly built world with the state written in — a deterministic function of the state.
//!
//! Encoding: `[MAGIC, byte count, bytes packed 6 per f64 as exact integers]`, so no payload is
//! ever a NaN and the cache survives any f64-preserving serialization.

use rapier3d::prelude::*;

/// Marks a Rapier snapshot ("RAPIERv1" as an exactly representable number).
const MAGIC: f64 = 5_265_620_145_730.0;
const BYTES_PER_SLOT: usize = 6;

/// The parts of a world that hold state, cloned without the pipelines' scratch buffers.
#[derive(Clone)]
pub struct WorldParts {
    /// Gravity, world frame, m/s².
    pub gravity: Vector,
    /// Timestep and solver settings.
    pub integration_parameters: IntegrationParameters,
    /// Island manager (active/sleeping sets and their order).
    pub islands: IslandManager,
    /// Broad phase (its BVH and pair order).
    pub broad_phase: BroadPhaseBvh,
    /// Narrow phase: contact manifolds with warm-start impulses.
    pub narrow_phase: NarrowPhase,
    /// Rigid bodies.
    pub bodies: RigidBodySet,
    /// Colliders.
    pub colliders: ColliderSet,
    /// Impulse joints.
    pub impulse_joints: ImpulseJointSet,
    /// Multibodies (the jointed tree).
    pub multibody_joints: MultibodyJointSet,
    /// Soft bodies (none in our scenes).
    pub soft_bodies: SoftBodySet,
}

impl WorldParts {
    /// Clones the state-holding parts of a world.
    pub fn of(world: &PhysicsWorld) -> Self {
        Self {
            gravity: world.gravity,
            integration_parameters: world.integration_parameters,
            islands: world.islands.clone(),
            broad_phase: world.broad_phase.clone(),
            narrow_phase: world.narrow_phase.clone(),
            bodies: world.bodies.clone(),
            colliders: world.colliders.clone(),
            impulse_joints: world.impulse_joints.clone(),
            multibody_joints: world.multibody_joints.clone(),
            soft_bodies: world.soft_bodies.clone(),
        }
    }

    /// A world with these parts and fresh pipelines.
    pub fn to_world(&self) -> PhysicsWorld {
        let parts = self.clone();
        PhysicsWorld {
            gravity: parts.gravity,
            integration_parameters: parts.integration_parameters,
            physics_pipeline: PhysicsPipeline::new(),
            collision_pipeline: CollisionPipeline::new(),
            islands: parts.islands,
            broad_phase: parts.broad_phase,
            narrow_phase: parts.narrow_phase,
            bodies: parts.bodies,
            colliders: parts.colliders,
            impulse_joints: parts.impulse_joints,
            multibody_joints: parts.multibody_joints,
            soft_bodies: parts.soft_bodies,
            ccd_solver: CCDSolver::new(),
        }
    }
}

/// Errors decoding a cache (the caller then restores cold).
#[derive(Debug, thiserror::Error)]
pub enum SnapshotError {
    /// The cache does not start with the snapshot marker.
    #[error("not a Rapier snapshot")]
    NotASnapshot,
    /// The marker is there but the payload does not decode.
    #[error("corrupt snapshot: {0}")]
    Corrupt(String),
}

/// Serializes a world into cache slots.
pub fn encode(world: &PhysicsWorld) -> Result<Vec<f64>, String> {
    let mut bytes = Vec::new();
    ciborium::into_writer(world, &mut bytes).map_err(|e| e.to_string())?;
    let mut out = Vec::with_capacity(2 + bytes.len().div_ceil(BYTES_PER_SLOT));
    out.push(MAGIC);
    out.push(bytes.len() as f64);
    for chunk in bytes.chunks(BYTES_PER_SLOT) {
        let mut word = [0u8; 8];
        word[..chunk.len()].copy_from_slice(chunk);
        out.push(u64::from_le_bytes(word) as f64);
    }
    Ok(out)
}

/// Deserializes cache slots written by [`encode`].
pub fn decode(cache: &[f64]) -> Result<PhysicsWorld, SnapshotError> {
    if cache.len() < 2 || cache[0] != MAGIC {
        return Err(SnapshotError::NotASnapshot);
    }
    let len = cache[1];
    let slots = &cache[2..];
    if !(len >= 0.0 && len.fract() == 0.0) || (len as usize).div_ceil(BYTES_PER_SLOT) != slots.len()
    {
        return Err(SnapshotError::Corrupt("length mismatch".into()));
    }
    let len = len as usize;
    let mut bytes = Vec::with_capacity(slots.len() * BYTES_PER_SLOT);
    for &slot in slots {
        if !(slot >= 0.0 && slot < (1u64 << 48) as f64 && slot.fract() == 0.0) {
            return Err(SnapshotError::Corrupt(format!("bad slot {slot}")));
        }
        bytes.extend_from_slice(&(slot as u64).to_le_bytes()[..BYTES_PER_SLOT]);
    }
    bytes.truncate(len);
    ciborium::from_reader(bytes.as_slice()).map_err(|e| SnapshotError::Corrupt(e.to_string()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn garbage_is_rejected_not_panicking() {
        assert!(matches!(decode(&[]), Err(SnapshotError::NotASnapshot)));
        assert!(matches!(
            decode(&[MAGIC, 7.0, 1.0]),
            Err(SnapshotError::Corrupt(_))
        ));
        assert!(matches!(
            decode(&[MAGIC, 3.0, f64::NAN]),
            Err(SnapshotError::Corrupt(_))
        ));
        assert!(matches!(
            decode(&[MAGIC, 3.0, 12345.0]),
            Err(SnapshotError::Corrupt(_))
        ));
    }

    #[test]
    fn a_world_round_trips() {
        let mut world = PhysicsWorld::new();
        world.insert(
            RigidBodyBuilder::dynamic().translation(Vector::new(0.0, 0.0, 1.0)),
            ColliderBuilder::ball(0.1),
        );
        world.step();
        let cache = encode(&world).expect("encode");
        let back = decode(&cache).expect("decode");
        let (a, b) = (world.bodies.iter().next(), back.bodies.iter().next());
        let (a, b) = (a.expect("body").1, b.expect("body").1);
        assert_eq!(a.position(), b.position());
        assert_eq!(a.linvel(), b.linvel());
    }
}
