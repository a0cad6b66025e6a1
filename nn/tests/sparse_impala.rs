//! Sparse3D-IMPALA-Net: shapes, determinism, recurrent semantics, gradients to every parameter,
//! and the CI learning proof: the default network (widths [16, 32, 32, 32], conv + max-pool
//! downsampling) tells sphere shells, flat box shells and closed cylinders apart (random
//! orientation, position, size and colour; 150–520 voxels of 5 mm each, through core's
//! voxelizer) with ≥ 90 % held-out accuracy after 80 Adam steps of 24 fresh clouds (a few
//! seconds in release mode on 2 cores).

use std::time::Instant;

use candle_core::{DType, Device, Tensor};
use candle_nn::{loss, AdamW, Optimizer, ParamsAdamW, VarMap};
use inhand_core::geometry::cloud::{voxelize, PointCloud, VoxelCloud};
use inhand_nn::nets::sparse_impala::{
    Downsample, SparseImpalaConfig, SparseImpalaError, SparseImpalaNet,
};
use inhand_nn::nets::StdKind;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

const VOXEL_M: f64 = 0.005;
const CLASSES: usize = 3;

/// A uniformly random rotation (from a normalized Gaussian quaternion) applied to `p`.
fn rotation(rng: &mut ChaCha8Rng) -> impl Fn([f32; 3]) -> [f32; 3] {
    let q: [f32; 4] = std::array::from_fn(|_| rng.sample::<f32, _>(StandardNormal));
    let n = q.iter().map(|v| v * v).sum::<f32>().sqrt().max(1e-6);
    let [w, x, y, z] = q.map(|v| v / n);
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
    move |p: [f32; 3]| std::array::from_fn(|i| m[i][0] * p[0] + m[i][1] * p[1] + m[i][2] * p[2])
}

/// Voxelized surface points (m) of class 0 (sphere shell, radius 22–30 mm), 1 (flat box shell,
/// half extents h × h × h/3, h = 22–28 mm) or 2 (closed cylinder, radius 8–11 mm, half height
/// 30–36 mm), rotated uniformly, shifted by up to ±5 cm and painted one random colour; ~4 points
/// per voxel face.
fn shape(rng: &mut ChaCha8Rng, class: usize) -> VoxelCloud {
    let density = 4.0 / (VOXEL_M * VOXEL_M) as f32;
    let mut local = Vec::new();
    match class {
        0 => {
            let r = rng.gen_range(0.022f32..0.030);
            for _ in 0..(4.0 * std::f32::consts::PI * r * r * density) as usize {
                let d: [f32; 3] = std::array::from_fn(|_| rng.sample(StandardNormal));
                let n = d.iter().map(|v| v * v).sum::<f32>().sqrt().max(1e-6);
                local.push(d.map(|v| v / n * r));
            }
        }
        1 => {
            // A flat box: half extents (h, h, h/3).
            let h = rng.gen_range(0.022f32..0.028);
            let half = [h, h, h / 3.0];
            let faces = [half[1] * half[2], half[0] * half[2], half[0] * half[1]];
            let total: f32 = faces.iter().sum();
            for _ in 0..(8.0 * total * density) as usize {
                let u = rng.gen_range(0.0..total);
                let axis = if u < faces[0] {
                    0
                } else if u < faces[0] + faces[1] {
                    1
                } else {
                    2
                };
                let mut p: [f32; 3] = std::array::from_fn(|i| rng.gen_range(-half[i]..half[i]));
                p[axis] = if rng.gen_bool(0.5) {
                    half[axis]
                } else {
                    -half[axis]
                };
                local.push(p);
            }
        }
        _ => {
            let (r, h) = (
                rng.gen_range(0.008f32..0.011),
                rng.gen_range(0.030f32..0.036),
            );
            let (side, cap) = (
                4.0 * std::f32::consts::PI * r * h,
                std::f32::consts::PI * r * r,
            );
            for _ in 0..((side + 2.0 * cap) * density) as usize {
                let a = rng.gen_range(0.0..std::f32::consts::TAU);
                if rng.gen_range(0.0..side + 2.0 * cap) < side {
                    local.push([r * a.cos(), r * a.sin(), rng.gen_range(-h..h)]);
                } else {
                    let rr = r * rng.gen_range(0.0f32..1.0).sqrt();
                    let z = if rng.gen_bool(0.5) { h } else { -h };
                    local.push([rr * a.cos(), rr * a.sin(), z]);
                }
            }
        }
    }
    let rot = rotation(rng);
    let shift: [f32; 3] = std::array::from_fn(|_| rng.gen_range(-0.05..0.05));
    let rgb: [f32; 3] = std::array::from_fn(|_| rng.gen_range(0.0..1.0));
    let mut cloud = PointCloud::default();
    for p in local {
        let p = rot(p);
        cloud.push(std::array::from_fn(|i| p[i] + shift[i]), rgb, false);
    }
    voxelize(&cloud, VOXEL_M).expect("voxelize")
}

/// `n` clouds cycling through the classes, and their labels.
fn dataset(rng: &mut ChaCha8Rng, n: usize) -> (Vec<VoxelCloud>, Vec<u32>) {
    let labels: Vec<u32> = (0..n).map(|i| (i % CLASSES) as u32).collect();
    let clouds = labels.iter().map(|&l| shape(rng, l as usize)).collect();
    (clouds, labels)
}

fn random_tensor(rng: &mut ChaCha8Rng, shape: (usize, usize)) -> Tensor {
    let v: Vec<f32> = (0..shape.0 * shape.1)
        .map(|_| rng.gen_range(-1.0..1.0))
        .collect();
    Tensor::from_vec(v, shape, &Device::Cpu).unwrap()
}

fn max_abs_diff(a: &Tensor, b: &Tensor) -> f32 {
    (a - b)
        .unwrap()
        .abs()
        .unwrap()
        .max_all()
        .unwrap()
        .to_scalar()
        .unwrap()
}

fn small_config() -> SparseImpalaConfig {
    SparseImpalaConfig {
        stem_channels: 8,
        stage_channels: vec![8, 16],
        cloud_embedding: 32,
        vector_dim: 6,
        vector_hidden: vec![16],
        gru_width: 16,
        action_dim: 4,
        ..Default::default()
    }
}

#[test]
fn shapes_are_right_outputs_finite_and_seeded() {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let cfg = SparseImpalaConfig::default();
    let (vm, vm2, vm3) = (VarMap::new(), VarMap::new(), VarMap::new());
    let net = SparseImpalaNet::new(cfg.clone(), &vm, 11, -1.0).unwrap();
    let same = SparseImpalaNet::new(cfg.clone(), &vm2, 11, -1.0).unwrap();
    let other = SparseImpalaNet::new(cfg.clone(), &vm3, 12, -1.0).unwrap();
    let (clouds, _) = dataset(&mut rng, 3);
    let refs: Vec<&VoxelCloud> = clouds.iter().collect();
    let input = net.input_from_clouds(&refs).unwrap();
    let levels = input.voxels_per_level();
    assert_eq!(levels.len(), cfg.stage_channels.len() + 1);
    assert!(levels.windows(2).all(|w| w[1] <= w[0]), "{levels:?}");
    let v = random_tensor(&mut rng, (3, cfg.vector_dim));
    let (out, h) = net.step(&input, Some(&v), None).unwrap();
    assert_eq!(out.mean.dims(), [3, cfg.action_dim]);
    assert_eq!(out.log_std.dims(), [1, cfg.action_dim]);
    assert!(out.value.is_none());
    assert_eq!(h.dims(), [3, cfg.gru_width]);
    let values: Vec<f32> = out.mean.flatten_all().unwrap().to_vec1().unwrap();
    assert!(values.iter().all(|x| x.is_finite()));
    assert!(values.iter().any(|&x| x != 0.0));
    let ls: Vec<f32> = out.log_std.flatten_all().unwrap().to_vec1().unwrap();
    assert!(ls.iter().all(|&x| x == -1.0));
    let (out2, h2) = same.step(&input, Some(&v), None).unwrap();
    assert_eq!(max_abs_diff(&out.mean, &out2.mean), 0.0);
    assert_eq!(max_abs_diff(&h, &h2), 0.0);
    let (out3, _) = other.step(&input, Some(&v), None).unwrap();
    assert!(max_abs_diff(&out.mean, &out3.mean) > 0.0);

    // Parameter counts match the config's formula, for the default and the paper size.
    let count = |vm: &VarMap| vm.all_vars().iter().map(|v| v.elem_count()).sum::<usize>();
    assert_eq!(count(&vm), cfg.parameter_count());
    let paper = SparseImpalaConfig::paper();
    let vp = VarMap::new();
    SparseImpalaNet::new(paper.clone(), &vp, 0, 0.0).unwrap();
    assert_eq!(count(&vp), paper.parameter_count());
    let with_aux = SparseImpalaConfig {
        aux_outputs: 154,
        ..small_config()
    };
    let va = VarMap::new();
    SparseImpalaNet::new(with_aux.clone(), &va, 0, 0.0).unwrap();
    assert_eq!(count(&va), with_aux.parameter_count());
    assert_eq!(
        with_aux.parameter_count(),
        small_config().parameter_count() + 16 * 154 + 154
    );
    println!(
        "parameters: default {}, paper {}",
        cfg.parameter_count(),
        paper.parameter_count()
    );
}

#[test]
fn empty_samples_sequences_and_resets_behave() {
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let cfg = small_config();
    let vm = VarMap::new();
    let net = SparseImpalaNet::new(cfg.clone(), &vm, 3, 0.0).unwrap();
    let (steps, batch) = (3, 2);
    let (clouds, _) = dataset(&mut rng, steps * batch);
    let refs: Vec<&VoxelCloud> = clouds.iter().collect();
    let v = random_tensor(&mut rng, (steps * batch, cfg.vector_dim));
    // keep[t][b]: sequence 1 restarts at step 2.
    let keep = [1.0f32, 1.0, 1.0, 1.0, 1.0, 0.0];
    let keep_t = Tensor::from_vec(keep.to_vec(), (steps, batch, 1), &Device::Cpu).unwrap();
    let h0 = random_tensor(&mut rng, (batch, cfg.gru_width));
    let input = net.input_from_clouds(&refs).unwrap();
    let (seq, h_end, _) = net
        .forward(&input, Some(&v), steps, batch, Some(&keep_t), Some(&h0))
        .unwrap();
    let mut h = h0.clone();
    for t in 0..steps {
        let mask = Tensor::from_vec(
            keep[t * batch..(t + 1) * batch].to_vec(),
            (batch, 1),
            &Device::Cpu,
        )
        .unwrap();
        h = h.broadcast_mul(&mask).unwrap();
        let step_in = net
            .input_from_clouds(&refs[t * batch..(t + 1) * batch])
            .unwrap();
        let (out, next) = net
            .step(
                &step_in,
                Some(&v.narrow(0, t * batch, batch).unwrap()),
                Some(&h),
            )
            .unwrap();
        let want = seq.mean.narrow(0, t * batch, batch).unwrap();
        assert!(max_abs_diff(&out.mean, &want) < 1e-5, "step {t}");
        h = next;
    }
    assert!(max_abs_diff(&h, &h_end) < 1e-5);

    // Empty samples (in the middle and at the end) embed as zeros and give finite actions.
    let empty = VoxelCloud::default();
    let input = net
        .input_from_clouds(&[&empty, refs[0], &empty, &empty])
        .unwrap();
    let emb = net.embed(&input).unwrap();
    assert_eq!(emb.dims(), [4, cfg.cloud_embedding]);
    let (out, _) = net
        .step(
            &input,
            Some(&random_tensor(&mut rng, (4, cfg.vector_dim))),
            None,
        )
        .unwrap();
    let values: Vec<f32> = out.mean.flatten_all().unwrap().to_vec1().unwrap();
    assert!(values.iter().all(|x| x.is_finite()));
    let all_empty = net.input_from_clouds(&[&empty, &empty]).unwrap();
    assert_eq!(
        net.embed(&all_empty).unwrap().dims(),
        [2, cfg.cloud_embedding]
    );

    // Bad inputs are typed errors, not panics.
    assert!(matches!(
        net.step(&input, None, None),
        Err(SparseImpalaError::Input(_))
    ));
    assert!(matches!(
        net.step(
            &input,
            Some(&random_tensor(&mut rng, (3, cfg.vector_dim))),
            None
        ),
        Err(SparseImpalaError::Input(_))
    ));
    assert!(matches!(
        net.forward(&input, Some(&v), steps, batch, None, None),
        Err(SparseImpalaError::Shape { .. })
    ));
    assert!(matches!(
        net.input(vec![[0, 0, 0, 0]], vec![1.0; 3], 1),
        Err(SparseImpalaError::Shape { .. })
    ));
    assert!(net.input(vec![[2, 0, 0, 0]], vec![1.0; 5], 2).is_err());
    assert!(net.input(vec![[0, 0, 0, 0]], vec![f32::NAN; 5], 1).is_err());
    assert!(net.input(vec![], vec![], 0).is_err());
}

#[test]
fn invalid_configs_are_rejected() {
    let vm = VarMap::new();
    let bad = [
        SparseImpalaConfig {
            stage_channels: vec![],
            ..Default::default()
        },
        SparseImpalaConfig {
            stage_channels: vec![16, 0],
            ..Default::default()
        },
        SparseImpalaConfig {
            gru_width: 0,
            ..Default::default()
        },
        SparseImpalaConfig {
            blocks_per_stage: 0,
            ..Default::default()
        },
        SparseImpalaConfig {
            vector_dim: 0,
            ..Default::default()
        },
        SparseImpalaConfig {
            action_dim: 0,
            ..Default::default()
        },
        SparseImpalaConfig {
            stage_channels: vec![8; 9],
            ..Default::default()
        },
        SparseImpalaConfig {
            aux_outputs: 5000,
            ..Default::default()
        },
    ];
    for cfg in bad {
        assert!(
            matches!(
                SparseImpalaNet::new(cfg.clone(), &vm, 0, 0.0),
                Err(SparseImpalaError::Config { .. })
            ),
            "{cfg:?}"
        );
    }
    let cfg: SparseImpalaConfig =
        serde_json::from_str(r#"{"stage_channels": [8, 8], "downsample": "strided_conv"}"#)
            .unwrap();
    assert_eq!(cfg.downsample, Downsample::StridedConv);
    assert_eq!(cfg.stage_channels, [8, 8]);
    assert!(serde_json::from_str::<SparseImpalaConfig>(r#"{"stage_widths": [8]}"#).is_err());
}

#[test]
fn gradients_reach_every_parameter() {
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let variants = [
        SparseImpalaConfig::default(),
        SparseImpalaConfig {
            downsample: Downsample::StridedConv,
            std: StdKind::StateDependent,
            aux_outputs: 5,
            ..small_config()
        },
    ];
    for cfg in variants {
        let vm = VarMap::new();
        let net = SparseImpalaNet::new(cfg.clone(), &vm, 5, -0.5).unwrap();
        let (steps, batch) = (2, 3);
        let (clouds, _) = dataset(&mut rng, steps * batch);
        let refs: Vec<&VoxelCloud> = clouds.iter().collect();
        let input = net.input_from_clouds(&refs).unwrap();
        let v = random_tensor(&mut rng, (steps * batch, cfg.vector_dim));
        let (out, _, aux) = net
            .forward(&input, Some(&v), steps, batch, None, None)
            .unwrap();
        assert_eq!(aux.is_some(), cfg.aux_outputs > 0);
        let target = random_tensor(&mut rng, (steps * batch, cfg.action_dim));
        let inv_var = (out.log_std.neg().unwrap() * 2.0).unwrap().exp().unwrap();
        let nll = (&out.mean - &target)
            .unwrap()
            .sqr()
            .unwrap()
            .broadcast_mul(&inv_var)
            .unwrap()
            .broadcast_add(&out.log_std)
            .unwrap()
            .sum_all()
            .unwrap();
        let loss = match &aux {
            Some(aux) => {
                assert_eq!(aux.dims(), [steps * batch, cfg.aux_outputs]);
                (nll + aux.sqr().unwrap().sum_all().unwrap()).unwrap()
            }
            None => nll,
        };
        let grads = loss.backward().unwrap();
        let data = vm.data().lock().unwrap();
        assert!(!data.is_empty());
        for (name, var) in data.iter() {
            let g = grads
                .get(var.as_tensor())
                .unwrap_or_else(|| panic!("{name}: no gradient"));
            let s: f32 = g.abs().unwrap().sum_all().unwrap().to_scalar().unwrap();
            assert!(s.is_finite() && s > 0.0, "{name}: gradient norm {s}");
        }
    }
}

#[test]
fn default_net_tells_spheres_boxes_and_cylinders_apart() {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let (test_clouds, test_labels) = dataset(&mut rng, 150);
    let voxels: Vec<usize> = test_clouds.iter().map(|c| c.len()).collect();
    let (lo, hi) = (voxels.iter().min().unwrap(), voxels.iter().max().unwrap());
    assert!(*lo >= 100 && *hi <= 1000, "voxels per cloud {lo}..{hi}");

    let start = Instant::now();
    let cfg = SparseImpalaConfig {
        vector_dim: 4,
        action_dim: CLASSES,
        ..Default::default()
    };
    let vm = VarMap::new();
    let net = SparseImpalaNet::new(cfg.clone(), &vm, 0, 0.0).unwrap();
    let params = ParamsAdamW {
        lr: 3e-3,
        weight_decay: 0.0,
        ..Default::default()
    };
    let mut opt = AdamW::new(vm.all_vars(), params).unwrap();
    let (iters, batch) = (80, 24);
    for _ in 0..iters {
        let (clouds, labels) = dataset(&mut rng, batch);
        let refs: Vec<&VoxelCloud> = clouds.iter().collect();
        let input = net.input_from_clouds(&refs).unwrap();
        // The vector input is noise here: the clouds alone carry the label.
        let v = random_tensor(&mut rng, (batch, cfg.vector_dim));
        let (out, _) = net.step(&input, Some(&v), None).unwrap();
        let target = Tensor::new(labels, &Device::Cpu).unwrap();
        let l = loss::cross_entropy(&out.mean, &target).unwrap();
        opt.backward_step(&l).unwrap();
    }
    let train_s = start.elapsed().as_secs_f64();
    let refs: Vec<&VoxelCloud> = test_clouds.iter().collect();
    let input = net.input_from_clouds(&refs).unwrap();
    let v = random_tensor(&mut rng, (refs.len(), cfg.vector_dim));
    let (out, _) = net.step(&input, Some(&v), None).unwrap();
    let pred: Vec<u32> = out
        .mean
        .to_dtype(DType::F32)
        .unwrap()
        .argmax(1)
        .unwrap()
        .to_vec1()
        .unwrap();
    let correct = pred
        .iter()
        .zip(&test_labels)
        .filter(|(p, l)| p == l)
        .count();
    let acc = correct as f64 / test_labels.len() as f64;
    println!(
        "held-out accuracy {:.1} % ({correct}/{}) after {train_s:.1} s of training \
         ({iters} steps × {batch} clouds, {lo}–{hi} voxels each)",
        acc * 100.0,
        test_labels.len()
    );
    assert!(acc >= 0.9, "accuracy {acc}");
}
