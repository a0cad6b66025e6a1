//! The voxel-cloud encoder of Sparse3D-IMPALA-Net: the coordinate pyramid a batch of clouds
//! needs ([`VoxelInput`]) and the sparse residual stages that turn it into one embedding per
//! sample ([`Encoder`]).

use std::sync::Arc;

use candle_core::{Device, Tensor};
use candle_nn::VarBuilder;

use super::{Downsample, SparseImpalaConfig, SparseImpalaError};
use crate::nets::linear::Linear;
use crate::sparse::{
    global_avg_pool, global_max_pool, sparse_max_pool, Coords, KernelMap, SparseConv3d,
};

/// Kernel volume of a 3×3×3 submanifold convolution.
const SUB_VOLUME: usize = 27;
/// Kernel volume of the 2×2×2 stride-2 convolution.
const DOWN_VOLUME: usize = 8;

/// One resolution of the pyramid: its voxels and their 3×3×3 submanifold neighbourhoods.
struct Level {
    coords: Coords,
    sub: Arc<KernelMap>,
}

/// A batch of voxel clouds ready for [`super::SparseImpalaNet`]: the input features and, for
/// every resolution the network visits, the voxel coordinates and kernel maps (built once; reuse
/// the same input for several passes over the same clouds, e.g. training epochs).
///
/// Samples are the rows of the batch (for a sequence, step-major: sample `t·batch + b`); a
/// sample without voxels is allowed and embeds its pooled features as zeros.
pub struct VoxelInput {
    features: Tensor,
    levels: Vec<Level>,
    /// 2×2×2 stride-2 maps from level `i` to level `i + 1`.
    downs: Vec<Arc<KernelMap>>,
    n_samples: usize,
}

impl VoxelInput {
    /// Builds the pyramid for `stages` downsamplings from `(sample, x, y, z)` voxel coordinates
    /// (voxel units, sample `< n_samples`) and their features (`coords.len() × voxel_features`,
    /// row-major, finite).
    pub(super) fn new(
        coords: Vec<[i32; 4]>,
        features: Vec<f32>,
        n_samples: usize,
        voxel_features: usize,
        stages: usize,
    ) -> Result<Self, SparseImpalaError> {
        if n_samples == 0 {
            return Err(SparseImpalaError::Input(
                "a batch needs at least one sample".into(),
            ));
        }
        if features.len() != coords.len() * voxel_features {
            return Err(SparseImpalaError::Shape {
                what: "voxel features (voxels × features per voxel)",
                expected: coords.len() * voxel_features,
                got: features.len(),
            });
        }
        if let Some(i) = coords
            .iter()
            .position(|c| c[0] < 0 || c[0] as usize >= n_samples)
        {
            return Err(SparseImpalaError::Input(format!(
                "voxel {i}: sample index {} outside 0..{n_samples}",
                coords[i][0]
            )));
        }
        if let Some(i) = features.iter().position(|f| !f.is_finite()) {
            return Err(SparseImpalaError::Input(format!(
                "voxel {}: non-finite feature",
                i / voxel_features.max(1)
            )));
        }
        let n = coords.len();
        let features = Tensor::from_vec(features, (n, voxel_features), &Device::Cpu)?;
        let mut coords = Coords::with_samples(coords, n_samples)?;
        let mut levels = Vec::with_capacity(stages + 1);
        let mut downs = Vec::with_capacity(stages);
        for _ in 0..stages {
            let (down, coarse) = KernelMap::downsample(&coords)?;
            let sub = KernelMap::submanifold(&coords, 3)?.into_shared();
            levels.push(Level { coords, sub });
            downs.push(down.into_shared());
            coords = coarse;
        }
        let sub = KernelMap::submanifold(&coords, 3)?.into_shared();
        levels.push(Level { coords, sub });
        Ok(Self {
            features,
            levels,
            downs,
            n_samples,
        })
    }

    /// Number of samples (rows of the embeddings and actions).
    pub fn n_samples(&self) -> usize {
        self.n_samples
    }

    /// Active voxels at each resolution, finest first (the input voxels, then after each
    /// downsampling).
    pub fn voxels_per_level(&self) -> Vec<usize> {
        self.levels.iter().map(|l| l.coords.len()).collect()
    }

    /// Number of downsamplings the pyramid was built for.
    pub(super) fn stages(&self) -> usize {
        self.downs.len()
    }

    /// Features per input voxel.
    pub(super) fn voxel_features(&self) -> usize {
        self.features.dims()[1]
    }
}

/// A sparse convolution weight's variable name with its fan-in and gain, for initialization.
pub(super) struct ConvInit {
    pub name: String,
    pub fan_in: usize,
    pub gain: f64,
}

fn conv(
    vb: VarBuilder,
    volume: usize,
    (c_in, c_out): (usize, usize),
    gain: f64,
    inits: &mut Vec<ConvInit>,
) -> Result<SparseConv3d, SparseImpalaError> {
    inits.push(ConvInit {
        name: format!("{}.weight", vb.prefix()),
        fan_in: volume * c_in,
        gain,
    });
    Ok(SparseConv3d::new(vb, volume, c_in, c_out, true)?)
}

/// Pre-activation residual block: `x + conv2(relu(conv1(relu(x))))`, 3×3×3 submanifold convs.
struct ResBlock {
    conv1: SparseConv3d,
    conv2: SparseConv3d,
}

impl ResBlock {
    fn forward(&self, x: &Tensor, map: &Arc<KernelMap>) -> Result<Tensor, SparseImpalaError> {
        let h = self.conv1.forward(&x.relu()?, map)?;
        let h = self.conv2.forward(&h.relu()?, map)?;
        Ok((x + h)?)
    }
}

/// How a stage halves the resolution.
enum Down {
    /// 2×2×2 stride-2 conv.
    Strided(SparseConv3d),
    /// 3×3×3 submanifold conv, then 2×2×2 stride-2 sparse max-pool.
    ConvPool(SparseConv3d),
}

/// One stage: downsampling to a new width, then residual blocks at the coarser resolution.
struct Stage {
    down: Down,
    blocks: Vec<ResBlock>,
}

/// Stem conv, residual stages, global max + avg pooling and the embedding layer (ELU).
pub(super) struct Encoder {
    stem: SparseConv3d,
    stages: Vec<Stage>,
    embed: Linear,
    embedding: usize,
}

impl Encoder {
    /// Creates the layers under `vb` (names `stem`, `stages.{i}.down` or `stages.{i}.conv`,
    /// `stages.{i}.blocks.{j}.conv1`/`conv2`, `embed`), appending every conv weight's
    /// initialization to `inits`. `cfg` must be valid.
    pub fn new(
        cfg: &SparseImpalaConfig,
        vb: VarBuilder,
        inits: &mut Vec<ConvInit>,
    ) -> Result<Self, SparseImpalaError> {
        let stem = conv(
            vb.pp("stem"),
            SUB_VOLUME,
            (cfg.voxel_features, cfg.stem_channels),
            1.0,
            inits,
        )?;
        // Residual branches start small (Fixup-style 1/√blocks on the last conv of each) so the
        // unnormalized residual stream does not grow with depth.
        let total_blocks = (cfg.stage_channels.len() * cfg.blocks_per_stage).max(1);
        let branch_gain = 1.0 / (total_blocks as f64).sqrt();
        let mut stages = Vec::with_capacity(cfg.stage_channels.len());
        let mut width = cfg.stem_channels;
        for (i, &c) in cfg.stage_channels.iter().enumerate() {
            let svb = vb.pp("stages").pp(i);
            let down = match cfg.downsample {
                Downsample::StridedConv => {
                    Down::Strided(conv(svb.pp("down"), DOWN_VOLUME, (width, c), 1.0, inits)?)
                }
                Downsample::ConvMaxPool => {
                    Down::ConvPool(conv(svb.pp("conv"), SUB_VOLUME, (width, c), 1.0, inits)?)
                }
            };
            let mut blocks = Vec::with_capacity(cfg.blocks_per_stage);
            for j in 0..cfg.blocks_per_stage {
                let bvb = svb.pp("blocks").pp(j);
                blocks.push(ResBlock {
                    conv1: conv(bvb.pp("conv1"), SUB_VOLUME, (c, c), 1.0, inits)?,
                    conv2: conv(bvb.pp("conv2"), SUB_VOLUME, (c, c), branch_gain, inits)?,
                });
            }
            stages.push(Stage { down, blocks });
            width = c;
        }
        let embed = Linear::new(2 * width, cfg.cloud_embedding, vb.pp("embed"))?;
        Ok(Self {
            stem,
            stages,
            embed,
            embedding: cfg.cloud_embedding,
        })
    }

    /// Number of downsampling stages (what [`VoxelInput`] must be built for).
    pub fn n_stages(&self) -> usize {
        self.stages.len()
    }

    /// `[input.n_samples() × embedding]` cloud embeddings.
    pub fn forward(&self, input: &VoxelInput) -> Result<Tensor, SparseImpalaError> {
        if input.stages() != self.stages.len() {
            return Err(SparseImpalaError::Shape {
                what: "pyramid levels (downsampling stages)",
                expected: self.stages.len(),
                got: input.stages(),
            });
        }
        let mut x = self.stem.forward(&input.features, &input.levels[0].sub)?;
        for (i, stage) in self.stages.iter().enumerate() {
            let (fine, coarse) = (&input.levels[i], &input.levels[i + 1]);
            // Pre-activation: the stem's output and each stage's residual stream pass a ReLU
            // before the next downsampling (stem → strided conv would otherwise be linear).
            let a = x.relu()?;
            x = match &stage.down {
                Down::Strided(c) => c.forward(&a, &input.downs[i])?,
                Down::ConvPool(c) => sparse_max_pool(&c.forward(&a, &fine.sub)?, &input.downs[i])?,
            };
            for block in &stage.blocks {
                x = block.forward(&x, &coarse.sub)?;
            }
        }
        let x = x.relu()?;
        let last = &input.levels[input.levels.len() - 1].coords;
        let pooled = Tensor::cat(&[global_max_pool(&x, last)?, global_avg_pool(&x, last)?], 1)?;
        Ok(self.embed.forward(&pooled, true)?)
    }

    /// Width of the embedding.
    pub fn embedding(&self) -> usize {
        self.embedding
    }
}
