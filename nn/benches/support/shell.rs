//! The voxel cloud the sparse engine's bench and example run on: a random spherical shell of
//! radius 0.1 m at 3 mm voxels, 6 mm thick (`benches/sparse_conv.rs`,
//! `examples/sparse_conv.rs`).

use inhand_nn::sparse::Coords;
use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// Voxels of the shell.
pub const VOXELS: usize = 20_000;
/// Voxel edge, m.
pub const VOXEL_M: f32 = 0.003;
/// Shell radius, m.
pub const RADIUS_M: f32 = 0.1;

/// Random points in a 6 mm thick shell until `VOXELS` voxels are occupied.
pub fn shell(rng: &mut ChaCha8Rng) -> Coords {
    let mut points = Vec::new();
    loop {
        for _ in 0..5000 {
            let d: [f32; 3] = std::array::from_fn(|_| rng.gen_range(-1.0f32..1.0));
            let n = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt().max(1e-6);
            let r = RADIUS_M + rng.gen_range(-VOXEL_M..VOXEL_M);
            points.push(d.map(|q| q / n * r));
        }
        let c = Coords::from_points(&[&points], VOXEL_M).expect("voxelize");
        if c.len() >= VOXELS {
            return Coords::new(c.coords()[..VOXELS].to_vec()).expect("coords");
        }
    }
}
