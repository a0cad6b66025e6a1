//! Learning proof for the sparse engine: a tiny sparse net (submanifold conv → ReLU → strided
//! conv → ReLU → global max-pool → linear) tells sphere shells from cube shells at random
//! poses and sizes (1–2 k voxels each) after a few seconds of training on fresh samples.

use std::time::Instant;

use candle_core::{DType, Device, Tensor};
use candle_nn::{linear, loss, AdamW, Linear, Module, Optimizer, ParamsAdamW, VarBuilder, VarMap};
use inhand_nn::sparse::{global_max_pool, Coords, KernelMap, SparseConv3d};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Surface points of a sphere (label 0, radius 9–12 voxels) or a cube (label 1, half side
/// 6–8 voxels), randomly rotated and shifted; units are voxels.
fn shape(rng: &mut ChaCha8Rng, cube: bool) -> Vec<[f32; 3]> {
    let unit = |rng: &mut ChaCha8Rng| -> [f32; 3] {
        loop {
            let d: [f32; 3] = std::array::from_fn(|_| rng.gen_range(-1.0f32..1.0));
            let n = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
            if n > 0.1 && n <= 1.0 {
                return d.map(|q| q / n);
            }
        }
    };
    // Random rotation from a unit quaternion.
    let q = {
        let a = unit(rng);
        let b: f32 = rng.gen_range(0.0..std::f32::consts::PI);
        [b.cos(), a[0] * b.sin(), a[1] * b.sin(), a[2] * b.sin()]
    };
    let rot = |p: [f32; 3]| -> [f32; 3] {
        let [w, x, y, z] = q;
        let m = [
            [
                1. - 2. * (y * y + z * z),
                2. * (x * y - w * z),
                2. * (x * z + w * y),
            ],
            [
                2. * (x * y + w * z),
                1. - 2. * (x * x + z * z),
                2. * (y * z - w * x),
            ],
            [
                2. * (x * z - w * y),
                2. * (y * z + w * x),
                1. - 2. * (x * x + y * y),
            ],
        ];
        std::array::from_fn(|i| m[i][0] * p[0] + m[i][1] * p[1] + m[i][2] * p[2])
    };
    let shift: [f32; 3] = std::array::from_fn(|_| rng.gen_range(0.0..1.0));
    let mut points = Vec::new();
    if cube {
        let h = rng.gen_range(6.0f32..8.0);
        for _ in 0..(24.0 * h * h * 3.0) as usize {
            let (axis, sign) = (rng.gen_range(0..3), if rng.gen_bool(0.5) { h } else { -h });
            let mut p: [f32; 3] = std::array::from_fn(|_| rng.gen_range(-h..h));
            p[axis] = sign;
            points.push(p);
        }
    } else {
        let r = rng.gen_range(9.0f32..12.0);
        for _ in 0..(4.0 * std::f32::consts::PI * r * r * 3.0) as usize {
            points.push(unit(rng).map(|q| q * r));
        }
    }
    points
        .into_iter()
        .map(|p| {
            let p = rot(p);
            std::array::from_fn(|i| p[i] + shift[i])
        })
        .collect()
}

struct Net {
    conv: SparseConv3d,
    down: SparseConv3d,
    head: Linear,
}

impl Net {
    fn forward(&self, clouds: &[Vec<[f32; 3]>]) -> Tensor {
        let refs: Vec<&[[f32; 3]]> = clouds.iter().map(|c| c.as_slice()).collect();
        let coords = Coords::from_points(&refs, 1.0).unwrap();
        let sub = KernelMap::submanifold(&coords, 3).unwrap().into_shared();
        let (down, coarse) = KernelMap::downsample(&coords).unwrap();
        let ones = Tensor::ones((coords.len(), 1), DType::F32, &Device::Cpu).unwrap();
        let h = self.conv.forward(&ones, &sub).unwrap().relu().unwrap();
        let h = self
            .down
            .forward(&h, &down.into_shared())
            .unwrap()
            .relu()
            .unwrap();
        let g = global_max_pool(&h, &coarse).unwrap();
        self.head.forward(&g).unwrap()
    }
}

fn batch(rng: &mut ChaCha8Rng, n: usize) -> (Vec<Vec<[f32; 3]>>, Vec<u32>) {
    let labels: Vec<u32> = (0..n).map(|i| (i % 2) as u32).collect();
    (labels.iter().map(|&l| shape(rng, l == 1)).collect(), labels)
}

#[test]
fn tiny_sparse_net_tells_spheres_from_cubes() {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let (probe, _) = batch(&mut rng, 2);
    for cloud in &probe {
        let n = Coords::from_points(&[cloud], 1.0).unwrap().len();
        assert!((1000..=2500).contains(&n), "{n} voxels");
    }
    let start = Instant::now();
    let vm = VarMap::new();
    let vb = VarBuilder::from_varmap(&vm, DType::F32, &Device::Cpu);
    let net = Net {
        conv: SparseConv3d::new(vb.pp("conv"), 27, 1, 16, true).unwrap(),
        down: SparseConv3d::new(vb.pp("down"), 8, 16, 32, true).unwrap(),
        head: linear(32, 2, vb.pp("head")).unwrap(),
    };
    // candle's own initialization draws from an unseeded generator: reinitialize from a seed so
    // the test measures the same run every time.
    inhand_nn::nets::init::initialize(&vm, 7, 0.0).unwrap();
    let params = ParamsAdamW {
        lr: 1e-2,
        weight_decay: 0.0,
        ..Default::default()
    };
    let mut opt = AdamW::new(vm.all_vars(), params).unwrap();
    for _ in 0..35 {
        let (clouds, labels) = batch(&mut rng, 16);
        let logits = net.forward(&clouds);
        let target = Tensor::new(labels, &Device::Cpu).unwrap();
        let l = loss::cross_entropy(&logits, &target).unwrap();
        opt.backward_step(&l).unwrap();
    }
    let train_s = start.elapsed().as_secs_f64();
    let (clouds, labels) = batch(&mut rng, 200);
    let pred: Vec<u32> = net.forward(&clouds).argmax(1).unwrap().to_vec1().unwrap();
    let acc = pred.iter().zip(&labels).filter(|(p, l)| p == l).count() as f64 / 200.0;
    println!(
        "accuracy {:.1} % after {train_s:.1} s of training",
        acc * 100.0
    );
    assert!(acc >= 0.95, "accuracy {acc}");
}
