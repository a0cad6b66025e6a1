//! Adam with per-group learning rates and global-norm gradient clipping, on the fused
//! multithreaded kernel. Master copies of the parameters live on the host; after each step they
//! are written back into the candle variables.

use std::collections::HashMap;

use candle_core::{backprop::GradStore, Device, Tensor, Var};

use crate::error::{LearnError, Result};
use inhand_nn::kernels::{self, simd::AdamStep};

/// A named set of variables sharing a learning rate.
pub struct ParamGroup {
    /// Learning rate of the group.
    pub lr: f64,
    names: Vec<String>,
    vars: Vec<Var>,
    params: Vec<Vec<f32>>,
    m: Vec<Vec<f32>>,
    v: Vec<Vec<f32>>,
}

impl ParamGroup {
    /// Variables sorted by name (a stable order keeps reductions deterministic).
    pub fn new(lr: f64, mut vars: Vec<(String, Var)>) -> Result<Self> {
        vars.sort_by(|a, b| a.0.cmp(&b.0));
        let mut group = Self {
            lr,
            names: vars.iter().map(|(n, _)| n.clone()).collect(),
            vars: vars.into_iter().map(|(_, v)| v).collect(),
            params: Vec::new(),
            m: Vec::new(),
            v: Vec::new(),
        };
        group.sync_from_vars()?;
        group.m = group.params.iter().map(|p| vec![0.0; p.len()]).collect();
        group.v = group.m.clone();
        Ok(group)
    }

    /// Re-reads the parameter values (after loading weights into the variables).
    pub fn sync_from_vars(&mut self) -> Result<()> {
        self.params = self
            .vars
            .iter()
            .map(|v| v.as_tensor().flatten_all()?.to_vec1::<f32>())
            .collect::<candle_core::Result<_>>()?;
        Ok(())
    }

    /// Scalars in the group's variables.
    pub fn parameter_count(&self) -> usize {
        self.params.iter().map(Vec::len).sum()
    }
}

/// Adam (β₁, β₂, ε as PyTorch; no weight decay) over several groups.
pub struct Adam {
    /// The parameter groups, each with its learning rate.
    pub groups: Vec<ParamGroup>,
    /// First-moment decay β₁.
    pub beta1: f64,
    /// Second-moment decay β₂.
    pub beta2: f64,
    /// Denominator guard ε.
    pub eps: f64,
    /// Clip the global gradient norm (over all groups) to this; 0 disables.
    pub max_grad_norm: f32,
    /// Steps taken (drives the bias correction).
    pub step_count: u64,
}

impl Adam {
    /// Adam over `groups`, with global-norm clipping at `update.max_grad_norm` (0 disables).
    pub fn new(
        groups: Vec<ParamGroup>,
        beta1: f64,
        beta2: f64,
        eps: f64,
        max_grad_norm: f32,
    ) -> Self {
        Self {
            groups,
            beta1,
            beta2,
            eps,
            max_grad_norm,
            step_count: 0,
        }
    }

    /// Re-reads every group's master copy from its variables: needed after weights are loaded
    /// into the variables of an optimizer that already exists (a step would otherwise write the
    /// old values back).
    pub fn sync_from_vars(&mut self) -> Result<()> {
        self.groups
            .iter_mut()
            .try_for_each(ParamGroup::sync_from_vars)
    }

    /// One step from the gradients of a backward pass; returns the gradient norm before
    /// clipping. Variables without a gradient get a zero gradient (Adam moments still decay).
    #[allow(clippy::needless_range_loop)] // parallel arrays indexed together
    pub fn step(&mut self, grads: &GradStore) -> Result<f32> {
        let mut host_grads: Vec<Vec<Vec<f32>>> = Vec::with_capacity(self.groups.len());
        let mut sum_sq = 0.0f64;
        for group in &self.groups {
            let mut gs = Vec::with_capacity(group.vars.len());
            for (var, p) in group.vars.iter().zip(&group.params) {
                let g = match grads.get(var.as_tensor()) {
                    Some(g) => g.flatten_all()?.to_vec1::<f32>()?,
                    None => vec![0.0; p.len()],
                };
                sum_sq += kernels::sum_squares(&g);
                gs.push(g);
            }
            host_grads.push(gs);
        }
        let norm = sum_sq.sqrt() as f32;
        if !norm.is_finite() {
            return Err(LearnError::NonFinite(format!("gradient norm {norm}")));
        }
        let grad_scale = if self.max_grad_norm > 0.0 && norm > self.max_grad_norm {
            self.max_grad_norm / (norm + 1e-6)
        } else {
            1.0
        };
        self.step_count += 1;
        let t = self.step_count as i32;
        let bc1 = 1.0 - self.beta1.powi(t);
        let bc2 = 1.0 - self.beta2.powi(t);
        for (group, gs) in self.groups.iter_mut().zip(&host_grads) {
            let step = AdamStep {
                beta1: self.beta1 as f32,
                beta2: self.beta2 as f32,
                step_size: (group.lr * bc2.sqrt() / bc1) as f32,
                eps_hat: (self.eps * bc2.sqrt()) as f32,
                grad_scale,
            };
            for i in 0..group.vars.len() {
                kernels::adam(
                    &mut group.params[i],
                    &gs[i],
                    &mut group.m[i],
                    &mut group.v[i],
                    step,
                );
                let var = &group.vars[i];
                let t = Tensor::from_slice(&group.params[i], var.shape(), var.device())?;
                var.set(&t)?;
            }
        }
        Ok(norm)
    }

    /// Clamps the parameter `name` (master copy and variable) into `[lo, hi]`, e.g. a floor
    /// on a log-std; returns whether the parameter exists.
    pub fn clamp_parameter(&mut self, name: &str, lo: f32, hi: f32) -> Result<bool> {
        for group in &mut self.groups {
            if let Some(i) = group.names.iter().position(|n| n == name) {
                let p = &mut group.params[i];
                if p.iter().any(|&x| x < lo || x > hi) {
                    p.iter_mut().for_each(|x| *x = x.clamp(lo, hi));
                    let var = &group.vars[i];
                    var.set(&Tensor::from_slice(p, var.shape(), var.device())?)?;
                }
                return Ok(true);
            }
        }
        Ok(false)
    }

    /// Moments as named tensors (`g{i}.{name}.m` / `.v`) for checkpoints.
    pub fn state_tensors(&self) -> Result<HashMap<String, Tensor>> {
        let mut out = HashMap::new();
        for (gi, group) in self.groups.iter().enumerate() {
            for (i, name) in group.names.iter().enumerate() {
                let shape = group.vars[i].shape();
                out.insert(
                    format!("g{gi}.{name}.m"),
                    Tensor::from_slice(&group.m[i], shape, &Device::Cpu)?,
                );
                out.insert(
                    format!("g{gi}.{name}.v"),
                    Tensor::from_slice(&group.v[i], shape, &Device::Cpu)?,
                );
            }
        }
        Ok(out)
    }

    /// Restores moments saved by [`Self::state_tensors`] and re-reads the parameters.
    pub fn load_state_tensors(
        &mut self,
        tensors: &HashMap<String, Tensor>,
        step_count: u64,
    ) -> Result<()> {
        for (gi, group) in self.groups.iter_mut().enumerate() {
            group.sync_from_vars()?;
            for (i, name) in group.names.iter().enumerate() {
                for (suffix, dst) in [("m", &mut group.m[i]), ("v", &mut group.v[i])] {
                    let key = format!("g{gi}.{name}.{suffix}");
                    let t = tensors.get(&key).ok_or_else(|| LearnError::Checkpoint {
                        path: key.clone().into(),
                        reason: "optimizer state lacks this tensor".into(),
                    })?;
                    let values = t.flatten_all()?.to_vec1::<f32>()?;
                    if values.len() != dst.len() {
                        return Err(LearnError::Checkpoint {
                            path: key.into(),
                            reason: format!("{} values, expected {}", values.len(), dst.len()),
                        });
                    }
                    *dst = values;
                }
            }
        }
        self.step_count = step_count;
        Ok(())
    }
}

/// Splits a `VarMap`'s variables into groups by name prefix (e.g. `actor.`, `critic.`).
pub fn vars_with_prefix(varmap: &candle_nn::VarMap, prefix: &str) -> Result<Vec<(String, Var)>> {
    let data = varmap
        .data()
        .lock()
        .map_err(|_| LearnError::Config("poisoned variable map".into()))?;
    Ok(data
        .iter()
        .filter(|(n, _)| n.starts_with(prefix))
        .map(|(n, v)| (n.clone(), v.clone()))
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn adam_matches_the_reference_formula_and_clips() {
        let dev = Device::Cpu;
        let var = Var::from_vec(vec![1.0f32, -2.0], 2, &dev).unwrap();
        let group = ParamGroup::new(0.1, vec![("p".into(), var.clone())]).unwrap();
        let mut adam = Adam::new(vec![group], 0.9, 0.999, 1e-8, 0.0);
        // loss = Σ p² → grad 2p. After one Adam step each parameter moves by lr·sign(g).
        let loss = var.as_tensor().sqr().unwrap().sum_all().unwrap();
        let norm = adam.step(&loss.backward().unwrap()).unwrap();
        assert!((norm - (4.0f32 + 16.0).sqrt()).abs() < 1e-5);
        let p = var.as_tensor().to_vec1::<f32>().unwrap();
        assert!(
            (p[0] - 0.9).abs() < 1e-5 && (p[1] + 1.9).abs() < 1e-5,
            "{p:?}"
        );
        // With clipping the moments see the scaled gradient, but the first step is still ±lr.
        adam.max_grad_norm = 0.5;
        let loss = var.as_tensor().sqr().unwrap().sum_all().unwrap();
        let norm = adam.step(&loss.backward().unwrap()).unwrap();
        assert!(norm > 0.5);
        assert_eq!(adam.state_tensors().unwrap().len(), 2);
    }
}
