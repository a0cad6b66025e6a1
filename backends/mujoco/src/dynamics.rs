//! Domain-randomized dynamics written into the compiled MuJoCo model.

use inhand_core::{DynamicsParams, SimError};

use crate::MujocoSimulator;

impl MujocoSimulator {
    pub(crate) fn apply_dynamics(&mut self, params: &DynamicsParams) -> Result<(), SimError> {
        params.check(&self.layout)?;
        let masses_changed = params.body_mass_kg != self.dynamics.body_mass_kg;
        let nominal_mass: Vec<f64> = self
            .scene
            .bodies
            .iter()
            .map(|b| b.inertial.mass_kg)
            .collect();
        let map = &self.map;
        // SAFETY: only parameter values are written (masses, inertias, friction, damping,
        // limits, gains); no size, address table, id or pointer of the model changes, which
        // is the contract of `model_mut`.
        let model = unsafe { self.data.model_mut() };

        for (b, (&mass, &nominal)) in params.body_mass_kg.iter().zip(&nominal_mass).enumerate() {
            let id = map.body_id[b];
            let scale = mass / nominal;
            model.body_mass_mut()[id] = mass;
            let i0 = self.nominal_inertia[id];
            model.body_inertia_mut()[id] = [i0[0] * scale, i0[1] * scale, i0[2] * scale];
        }
        for (g, &mu) in params.geom_friction.iter().enumerate() {
            model.geom_friction_mut()[map.geom_id[g]][0] = mu;
        }
        for (j, (&damping, &[lo, hi])) in params
            .joint_damping
            .iter()
            .zip(&params.joint_range_rad)
            .enumerate()
        {
            model.dof_damping_mut()[map.joint_dof[j]] = damping;
            let id = map.joint_id[j];
            model.jnt_range_mut()[id] = [lo, hi];
            model.jnt_limited_mut()[id] = lo.is_finite() || hi.is_finite();
        }
        for (a, (&kp, &kd)) in params
            .actuator_kp
            .iter()
            .zip(&params.actuator_kd)
            .enumerate()
        {
            let id = map.actuator_id[a];
            // Position servo: force = gain·ctrl + bias = kp·ctrl − kp·q − kd·q̇.
            // SAFETY: `gainprm` is a plain parameter array; writing values keeps every model
            // invariant (mujoco-rs marks it unsafe only because gain types read it).
            unsafe { model.actuator_gainprm_mut()[id][0] = kp };
            let bias = &mut model.actuator_biasprm_mut()[id];
            bias[1] = -kp;
            bias[2] = -kd;
        }
        for (c, (&stiffness, &damping)) in params
            .coupling_stiffness_nm_per_rad
            .iter()
            .zip(&params.coupling_damping_nm_s_per_rad)
            .enumerate()
        {
            let id = map.tendon_id[c];
            model.tendon_stiffness_mut()[id] = stiffness;
            model.tendon_damping_mut()[id] = damping;
        }
        if masses_changed {
            // MuJoCo caches mass-derived constants at compile time (the diagonal mass of
            // "simple" bodies `dof_M0`, `body_subtreemass`, `*_invweight0`); without
            // recomputing them a heavier free body would fall faster than gravity.
            // mj_setConst uses the data as scratch space, so the state is saved around it
            // (bit-exact, warm start included).
            let state = self.read_state();
            self.data.set_const();
            self.write_state(&state)?;
        }
        self.dynamics = params.clone();
        Ok(())
    }
}
