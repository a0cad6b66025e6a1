//! Sparse3D-IMPALA-Net: the vision student's policy network (paper §3.3, appendix "Network
//! architecture"; the authors' later dexenv code for the stage layout).
//!
//! ```text
//! voxels [n × F] (colour, occupancy, goal flag)
//!   └ stem: 3×3×3 submanifold conv F → C₀
//!   └ stage i (×len(stage_channels)):
//!       relu → downsample to width Cᵢ: 3×3×3 submanifold conv + 2×2×2 stride-2 sparse max-pool
//!       (default), or a 2×2×2 stride-2 conv
//!       blocks_per_stage × pre-activation residual block: x + conv(relu(conv(relu(x))))
//!   └ relu → per sample: global max ‖ global avg [2·C_last] → linear + ELU → cloud embedding
//! (q, a_{t−1}) [vector_dim] → ELU MLP (vector_hidden) ─┐
//! cloud embedding ─────────────────────────────────────┴ concat → GRU (gru_width) → mean head
//! log-std: a free parameter per action (state-independent) or a linear head on the GRU output
//! optional auxiliary head: linear on the GRU output (`aux_outputs`; trained, never acted on)
//! ```
//!
//! Every conv has a bias; weights are He-uniform, the second conv of each residual branch scaled
//! by `1/√(total blocks)`; dense layers and the GRU follow [`super::init`] (PyTorch defaults, the
//! mean head scaled by 0.01). The sequence forward resets the hidden state where `keep` is 0,
//! like [`super::gru::Trunk`]; gradients come from candle's autograd (the sparse ops, the fused
//! GRU cell and bias + ELU all have backward passes).
//!
//! Differences from the paper / dexenv:
//! * No batch normalization: the residual branches are scaled down at initialization instead
//!   (DAgger minibatches are small and correlated, and batch statistics cost a pass on 2 cores).
//! * The engine has no 3×3×3 strided conv. The default downsampling is IMPALA's own conv +
//!   max-pool ([`Downsample::ConvMaxPool`]); the engine's 2×2×2 stride-2 conv
//!   ([`Downsample::StridedConv`]) is about 2× cheaper but its non-overlapping, offset-specific
//!   kernels alias with the object's position on the grid: on the CI shape task it reached
//!   71 % held-out accuracy where conv + max-pool reached 94 % after the same 60 steps.
//! * A stem conv (`stem_channels`) lifts the voxel features before the first stage.
//! * Defaults are the authors' class default widths [16, 32, 32, 32] with 256-wide embedding and
//!   GRU; [`SparseImpalaConfig::paper`] gives the paper-size [32, 64, 128, 256].
//! * The GRU is a single layer; there is no critic (the student is trained by DAgger).
//!
//! Variable names under the caller's `VarBuilder` prefix (checkpoint names): `stem.*`,
//! `stages.{i}.conv.*` (conv + max-pool) or `stages.{i}.down.*` (strided),
//! `stages.{i}.blocks.{j}.conv1.*` / `conv2.*`, `embed.*`, `vector.{k}.*`,
//! `gru.{weight,bias}_{ih,hh}_l0`, `mu.*`, `log_std` or `log_std_head.*`, and `aux.*`.

mod encoder;

pub use encoder::VoxelInput;

use candle_core::{DType, Device, Tensor};
use candle_nn::{VarBuilder, VarMap};
use inhand_core::geometry::cloud::{VoxelCloud, VOXEL_FEATURES};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use thiserror::Error;

use super::actor_critic::{std_parameters, PolicyOut, StdKind};
use super::gru::Gru;
use super::linear::Linear;
use super::mlp::Mlp;
use crate::sparse::SparseError;
use encoder::{ConvInit, Encoder};

/// Largest channel width, embedding, vector or GRU width accepted.
pub const MAX_WIDTH: usize = 4096;
/// Most downsampling stages (each halves the 16-bit voxel coordinates).
pub const MAX_STAGES: usize = 8;
/// Most residual blocks per stage.
pub const MAX_BLOCKS_PER_STAGE: usize = 16;

const LOG_STD_MIN: f64 = -5.0;
const LOG_STD_MAX: f64 = 2.0;

/// Errors of Sparse3D-IMPALA-Net: an invalid configuration, a malformed input, or a failure of
/// the sparse engine or candle.
#[derive(Debug, Error)]
pub enum SparseImpalaError {
    /// A configuration field out of range.
    #[error("sparse-impala config: {field} = {value}: {reason}")]
    Config {
        /// The config field.
        field: &'static str,
        /// Its value, printed.
        value: String,
        /// The domain it must lie in.
        reason: &'static str,
    },
    /// An input of the wrong size.
    #[error("sparse-impala input: {what}: expected {expected}, got {got}")]
    Shape {
        /// Which input.
        what: &'static str,
        /// Size required.
        expected: usize,
        /// Size given.
        got: usize,
    },
    /// Any other malformed input.
    #[error("sparse-impala input: {0}")]
    Input(String),
    /// The sparse convolution engine refused an input.
    #[error(transparent)]
    Sparse(#[from] SparseError),
    /// A tensor operation failed.
    #[error(transparent)]
    Candle(#[from] candle_core::Error),
}

/// Result of Sparse3D-IMPALA-Net.
pub type Result<T> = std::result::Result<T, SparseImpalaError>;

/// How each stage halves the voxel resolution.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Downsample {
    /// A 3×3×3 submanifold conv at the finer resolution, then a 2×2×2 stride-2 sparse max-pool
    /// (IMPALA's conv + max-pool; 27 offsets at the finer resolution). The default.
    ConvMaxPool,
    /// A 2×2×2 stride-2 sparse conv (8 offsets, about 2× cheaper per pass, but less
    /// shift-invariant: see the module docs).
    StridedConv,
}

/// Sizes of Sparse3D-IMPALA-Net. Defaults: the authors' class-default widths, 5 voxel features
/// (core's voxelizer), and the Shadow Hand's 24 joint positions + 20 previous actions.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SparseImpalaConfig {
    /// Features per input voxel (core's `VOXEL_FEATURES`: r, g, b, occupancy, goal).
    pub voxel_features: usize,
    /// Output width of the stem conv.
    pub stem_channels: usize,
    /// Width of each stage; one 2× downsampling per stage.
    pub stage_channels: Vec<usize>,
    /// Residual blocks per stage (two 3×3×3 convs each).
    pub blocks_per_stage: usize,
    /// How stages downsample.
    pub downsample: Downsample,
    /// Width of the cloud embedding.
    pub cloud_embedding: usize,
    /// Width of the low-dimensional input (joint positions and previous action); 0 = none.
    pub vector_dim: usize,
    /// ELU layer widths of the vector input's MLP (empty: fed to the GRU as is).
    pub vector_hidden: Vec<usize>,
    /// Width of the GRU's hidden state.
    pub gru_width: usize,
    /// Action dimensions.
    pub action_dim: usize,
    /// Log-std parameterization.
    pub std: StdKind,
    /// Width of an auxiliary linear head on the GRU output (0 = none): the vision DAgger
    /// trains it to predict the teacher's normalized privileged observation
    /// (`student.aux_coef`); acting ignores it.
    pub aux_outputs: usize,
}

impl Default for SparseImpalaConfig {
    fn default() -> Self {
        Self {
            voxel_features: VOXEL_FEATURES,
            stem_channels: 16,
            stage_channels: vec![16, 32, 32, 32],
            blocks_per_stage: 2,
            downsample: Downsample::ConvMaxPool,
            cloud_embedding: 256,
            vector_dim: 44,
            vector_hidden: vec![128],
            gru_width: 256,
            action_dim: 20,
            std: StdKind::StateIndependent,
            aux_outputs: 0,
        }
    }
}

impl SparseImpalaConfig {
    /// The paper-size network: stages [32, 64, 128, 256], stem 32, embedding and GRU 256.
    pub fn paper() -> Self {
        Self {
            stem_channels: 32,
            stage_channels: vec![32, 64, 128, 256],
            ..Self::default()
        }
    }

    /// Checks every size; errors name the offending field.
    pub fn validate(&self) -> Result<()> {
        let bad = |field, value: String, reason| {
            Err(SparseImpalaError::Config {
                field,
                value,
                reason,
            })
        };
        let width = |field, v: usize| {
            if (1..=MAX_WIDTH).contains(&v) {
                Ok(())
            } else {
                bad(field, v.to_string(), "must be in 1..=4096")
            }
        };
        width("voxel_features", self.voxel_features)?;
        width("stem_channels", self.stem_channels)?;
        width("cloud_embedding", self.cloud_embedding)?;
        width("gru_width", self.gru_width)?;
        width("action_dim", self.action_dim)?;
        if self.stage_channels.is_empty() || self.stage_channels.len() > MAX_STAGES {
            return bad(
                "stage_channels",
                format!("{:?}", self.stage_channels),
                "needs 1..=8 stages",
            );
        }
        for &c in &self.stage_channels {
            width("stage_channels", c)?;
        }
        if !(1..=MAX_BLOCKS_PER_STAGE).contains(&self.blocks_per_stage) {
            return bad(
                "blocks_per_stage",
                self.blocks_per_stage.to_string(),
                "must be in 1..=16",
            );
        }
        if self.vector_dim > MAX_WIDTH {
            return bad(
                "vector_dim",
                self.vector_dim.to_string(),
                "must be at most 4096",
            );
        }
        if self.vector_dim == 0 && !self.vector_hidden.is_empty() {
            return bad(
                "vector_hidden",
                format!("{:?}", self.vector_hidden),
                "must be empty without a vector input",
            );
        }
        for &w in &self.vector_hidden {
            width("vector_hidden", w)?;
        }
        if self.aux_outputs > MAX_WIDTH {
            return bad(
                "aux_outputs",
                self.aux_outputs.to_string(),
                "must be at most 4096",
            );
        }
        Ok(())
    }

    /// Width of the vector branch's output (0 without a vector input).
    fn vector_out(&self) -> usize {
        self.vector_hidden
            .last()
            .copied()
            .unwrap_or(self.vector_dim)
    }

    /// Number of scalar parameters of the network (what [`SparseImpalaNet::build`] creates).
    pub fn parameter_count(&self) -> usize {
        let conv = |k: usize, i: usize, o: usize| k * i * o + o;
        let dense = |i: usize, o: usize| i * o + o;
        let mut n = conv(27, self.voxel_features, self.stem_channels);
        let mut width = self.stem_channels;
        for &c in &self.stage_channels {
            n += match self.downsample {
                Downsample::StridedConv => conv(8, width, c),
                Downsample::ConvMaxPool => conv(27, width, c),
            };
            n += self.blocks_per_stage * 2 * conv(27, c, c);
            width = c;
        }
        n += dense(2 * width, self.cloud_embedding);
        let mut last = self.vector_dim;
        for &w in &self.vector_hidden {
            n += dense(last, w);
            last = w;
        }
        let (inp, h) = (self.cloud_embedding + self.vector_out(), self.gru_width);
        n += 3 * h * (inp + h) + 6 * h;
        n += dense(h, self.action_dim);
        n += match self.std {
            StdKind::StateIndependent => self.action_dim,
            StdKind::StateDependent => dense(h, self.action_dim),
        };
        if self.aux_outputs > 0 {
            n += dense(h, self.aux_outputs);
        }
        n
    }
}

/// Sparse3D-IMPALA-Net (see the module docs): voxel clouds + a low-dimensional vector → GRU →
/// Gaussian action head. CPU f32 only (the sparse engine runs on the CPU).
pub struct SparseImpalaNet {
    cfg: SparseImpalaConfig,
    encoder: Encoder,
    vector: Option<Mlp>,
    gru: Gru,
    mu: Linear,
    log_std: Option<Tensor>,
    log_std_head: Option<Linear>,
    aux: Option<Linear>,
    conv_inits: Vec<ConvInit>,
}

fn name_hash(name: &str) -> u64 {
    // FNV-1a: stable across runs and platforms.
    name.bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| {
        (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
    })
}

impl SparseImpalaNet {
    /// Builds the network into `varmap` (names at its root) and initializes every variable of
    /// `varmap` deterministically from `seed` (the log-std parameter or head bias to
    /// `network.init_log_std`).
    pub fn new(
        cfg: SparseImpalaConfig,
        varmap: &VarMap,
        seed: u64,
        init_log_std: f32,
    ) -> Result<Self> {
        let vb = VarBuilder::from_varmap(varmap, DType::F32, &Device::Cpu);
        let net = Self::build(cfg, vb)?;
        net.initialize(varmap, seed, init_log_std)?;
        Ok(net)
    }

    /// Builds the layers under `vb` (CPU) without setting values: load a checkpoint into the
    /// variables, or call [`Self::initialize`]. Errors on an invalid `cfg`.
    pub fn build(cfg: SparseImpalaConfig, vb: VarBuilder) -> Result<Self> {
        cfg.validate()?;
        if !vb.device().is_cpu() {
            return Err(SparseImpalaError::Input(
                "the sparse engine runs on the CPU only".into(),
            ));
        }
        let mut conv_inits = Vec::new();
        let encoder = Encoder::new(&cfg, vb.clone(), &mut conv_inits)?;
        let vector = (cfg.vector_dim > 0)
            .then(|| Mlp::new(cfg.vector_dim, &cfg.vector_hidden, vb.pp("vector")))
            .transpose()?;
        let gru = Gru::new(
            encoder.embedding() + cfg.vector_out(),
            cfg.gru_width,
            vb.pp("gru"),
        )?;
        let mu = Linear::new(cfg.gru_width, cfg.action_dim, vb.pp("mu"))?;
        let (log_std, log_std_head) = std_parameters(cfg.std, cfg.gru_width, cfg.action_dim, &vb)?;
        let aux = (cfg.aux_outputs > 0)
            .then(|| Linear::new(cfg.gru_width, cfg.aux_outputs, vb.pp("aux")))
            .transpose()?;
        Ok(Self {
            cfg,
            encoder,
            vector,
            gru,
            mu,
            log_std,
            log_std_head,
            aux,
            conv_inits,
        })
    }

    /// Sets every variable of `varmap` from `seed`: [`super::init::initialize`] for dense
    /// layers, the GRU and the log-std, then He-uniform sparse conv weights (bound
    /// `gain·√(6 / (K·C_in))`). `varmap` must be the one the network was built in.
    pub fn initialize(&self, varmap: &VarMap, seed: u64, init_log_std: f32) -> Result<()> {
        super::init::initialize(varmap, seed, init_log_std)?;
        let data = varmap
            .data()
            .lock()
            .map_err(|_| SparseImpalaError::Input("poisoned varmap".into()))?;
        for init in &self.conv_inits {
            let var = data.get(&init.name).ok_or_else(|| {
                SparseImpalaError::Input(format!("variable {} not in the varmap", init.name))
            })?;
            let dims = var.dims().to_vec();
            let count: usize = dims.iter().product();
            let bound = (init.gain * (6.0 / init.fan_in.max(1) as f64).sqrt()) as f32;
            let mut rng = ChaCha8Rng::seed_from_u64(seed ^ name_hash(&init.name) ^ 0x5eed_c0de);
            let values: Vec<f32> = (0..count).map(|_| rng.gen_range(-bound..=bound)).collect();
            var.set(&Tensor::from_vec(values, dims, var.device())?)?;
        }
        Ok(())
    }

    /// The configuration the network was built with.
    pub fn config(&self) -> &SparseImpalaConfig {
        &self.cfg
    }

    /// Prepares a batch from `(sample, x, y, z)` voxel coordinates and their features
    /// (`coords.len() × voxel_features`, row-major), e.g. what `VoxelCloud::batch` returns, for
    /// `n_samples` samples (samples may be empty). Builds every kernel map the network needs.
    pub fn input(
        &self,
        coords: Vec<[i32; 4]>,
        features: Vec<f32>,
        n_samples: usize,
    ) -> Result<VoxelInput> {
        VoxelInput::new(
            coords,
            features,
            n_samples,
            self.cfg.voxel_features,
            self.encoder.n_stages(),
        )
    }

    /// [`Self::input`] from voxel clouds, sample `b` being `clouds[b]`.
    pub fn input_from_clouds(&self, clouds: &[&VoxelCloud]) -> Result<VoxelInput> {
        let (coords, features) = VoxelCloud::batch(clouds);
        self.input(coords, features, clouds.len())
    }

    /// Cloud embeddings `[input.n_samples() × cloud_embedding]`.
    pub fn embed(&self, input: &VoxelInput) -> Result<Tensor> {
        if input.voxel_features() != self.cfg.voxel_features {
            return Err(SparseImpalaError::Shape {
                what: "features per voxel",
                expected: self.cfg.voxel_features,
                got: input.voxel_features(),
            });
        }
        self.encoder.forward(input)
    }

    /// Zero hidden state `[batch × gru_width]`.
    pub fn zero_hidden(&self, batch: usize) -> Result<Tensor> {
        Ok(Tensor::zeros(
            (batch, self.cfg.gru_width),
            DType::F32,
            &Device::Cpu,
        )?)
    }

    /// One step for `batch` samples: `input` of `batch` clouds, `vector: [batch × vector_dim]`
    /// (`None` iff `vector_dim` is 0), hidden state `h` (`None` = zeros). Returns the policy
    /// outputs (no value) and the next hidden state.
    pub fn step(
        &self,
        input: &VoxelInput,
        vector: Option<&Tensor>,
        h: Option<&Tensor>,
    ) -> Result<(PolicyOut, Tensor)> {
        let (out, h, _) = self.forward(input, vector, 1, input.n_samples(), None, h)?;
        Ok((out, h))
    }

    /// `steps × batch` samples in step-major order (sample `t·batch + b` of `input`, row
    /// `t·batch + b` of `vector: [steps·batch × vector_dim]`). `keep: [steps × batch × 1]` is 0
    /// where a step starts an episode (the hidden state is zeroed before it), 1 elsewhere;
    /// `h0: [batch × gru_width]` (`None` = zeros). Returns the outputs for every row
    /// (`mean: [steps·batch × action_dim]`), the hidden state after the last step, and the
    /// auxiliary head's output `[steps·batch × aux_outputs]` (`None` without one).
    pub fn forward(
        &self,
        input: &VoxelInput,
        vector: Option<&Tensor>,
        steps: usize,
        batch: usize,
        keep: Option<&Tensor>,
        h0: Option<&Tensor>,
    ) -> Result<(PolicyOut, Tensor, Option<Tensor>)> {
        let rows = steps * batch;
        if steps == 0 || batch == 0 || input.n_samples() != rows {
            return Err(SparseImpalaError::Shape {
                what: "clouds (steps × batch, both ≥ 1)",
                expected: rows.max(1),
                got: input.n_samples(),
            });
        }
        self.forward_embedded(&self.embed(input)?, vector, steps, batch, keep, h0)
    }

    /// [`Self::forward`] from cloud embeddings `[steps·batch × cloud_embedding]` (what
    /// [`Self::embed`] returns, some rows perhaps computed without gradient): the dense part alone.
    pub fn forward_embedded(
        &self,
        cloud: &Tensor,
        vector: Option<&Tensor>,
        steps: usize,
        batch: usize,
        keep: Option<&Tensor>,
        h0: Option<&Tensor>,
    ) -> Result<(PolicyOut, Tensor, Option<Tensor>)> {
        let rows = steps * batch;
        if steps == 0 || batch == 0 || cloud.dims() != [rows, self.cfg.cloud_embedding] {
            return Err(SparseImpalaError::Input(format!(
                "cloud embeddings of shape {:?}, expected [{rows}, {}] (steps × batch, both ≥ 1)",
                cloud.dims(),
                self.cfg.cloud_embedding
            )));
        }
        let cloud = cloud.clone();
        let x = match (&self.vector, vector) {
            (Some(mlp), Some(v)) => {
                let dims = v.dims();
                if dims != [rows, self.cfg.vector_dim] {
                    return Err(SparseImpalaError::Input(format!(
                        "vector input of shape {dims:?}, expected [{rows}, {}]",
                        self.cfg.vector_dim
                    )));
                }
                Tensor::cat(&[cloud, mlp.forward(&v.to_dtype(DType::F32)?)?], 1)?
            }
            (None, None) => cloud,
            (Some(_), None) => {
                return Err(SparseImpalaError::Input(
                    "the network takes a vector input".into(),
                ))
            }
            (None, Some(_)) => {
                return Err(SparseImpalaError::Input(
                    "vector_dim is 0: no vector input expected".into(),
                ))
            }
        };
        if let Some(k) = keep {
            if k.dims() != [steps, batch, 1] {
                return Err(SparseImpalaError::Input(format!(
                    "keep of shape {:?}, expected [{steps}, {batch}, 1]",
                    k.dims()
                )));
            }
        }
        let width = self.cfg.gru_width;
        let h = match h0 {
            Some(h) if h.dims() == [batch, width] => h.clone(),
            Some(h) => {
                return Err(SparseImpalaError::Input(format!(
                    "hidden state of shape {:?}, expected [{batch}, {width}]",
                    h.dims()
                )))
            }
            None => self.zero_hidden(batch)?,
        };
        let (features, h) = self.gru.unroll(&x, steps, batch, keep, h)?;
        let mean = self.mu.forward(&features, false)?;
        let log_std = match (&self.log_std, &self.log_std_head) {
            (Some(p), _) => p.clone(),
            (_, Some(head)) => head
                .forward(&features, false)?
                .clamp(LOG_STD_MIN, LOG_STD_MAX)?,
            (None, None) => {
                return Err(SparseImpalaError::Input(
                    "no log-std parameterization built".into(),
                ))
            }
        };
        let aux = self
            .aux
            .as_ref()
            .map(|head| head.forward(&features, false))
            .transpose()?;
        Ok((
            PolicyOut {
                mean,
                log_std,
                value: None,
            },
            h,
            aux,
        ))
    }
}
