//! Random compositional pattern-producing networks (CPPNs), the shape generator of EGAD.
//!
//! A network maps the inputs `(x, y, z, r_xy, r_xz, r_yz, r_xyz, bias)` of a voxel centre in
//! `[-1, 1]³` through a random feed-forward graph of sin / sigmoid / gauss / identity nodes to
//! one sigmoid output in (0, 1); thresholding that output at 0.5 gives the raw shape.

use rand::Rng;

/// Number of network inputs (see the module doc).
pub const INPUTS: usize = 8;

/// Node activation functions of EGAD's CPPNs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Activation {
    /// `sin(x)`.
    Sin,
    /// `1 / (1 + e^−x)`.
    Sigmoid,
    /// `e^(−x²)`.
    Gauss,
    /// `x`.
    Identity,
}

impl Activation {
    fn apply(self, x: f64) -> f64 {
        match self {
            Activation::Sin => x.sin(),
            Activation::Sigmoid => sigmoid(x),
            Activation::Gauss => (-x * x).exp(),
            Activation::Identity => x,
        }
    }
}

fn sigmoid(x: f64) -> f64 {
    1.0 / (1.0 + (-x).exp())
}

/// One hidden or output node: activation of a weighted sum of earlier values.
#[derive(Clone, Debug, PartialEq)]
struct Node {
    activation: Activation,
    /// `(source value index, weight)`; sources are inputs or earlier nodes.
    links: Vec<(usize, f64)>,
}

/// A random feed-forward CPPN.
#[derive(Clone, Debug, PartialEq)]
pub struct Cppn {
    hidden: Vec<Node>,
    output: Node,
    /// Input scale: larger values give more, finer features.
    frequency: f64,
    /// Pull towards the grid centre, so shapes are bounded blobs rather than slabs.
    envelope: f64,
}

impl Cppn {
    /// Samples a network; everything is drawn from `rng`, so a seeded rng gives the same net.
    pub fn random<R: Rng + ?Sized>(rng: &mut R) -> Self {
        let n_hidden = rng.gen_range(2..=10);
        let activations = [
            Activation::Sin,
            Activation::Sigmoid,
            Activation::Gauss,
            Activation::Identity,
        ];
        let mut hidden = Vec::with_capacity(n_hidden);
        for h in 0..n_hidden {
            let available = INPUTS + h;
            let n_links = rng.gen_range(1..=available.min(4));
            let links = (0..n_links)
                .map(|_| (rng.gen_range(0..available), gaussian(rng) * 2.0))
                .collect();
            hidden.push(Node {
                activation: activations[rng.gen_range(0..activations.len())],
                links,
            });
        }
        // The output reads every hidden node (so none is dead) and maybe a few inputs.
        let mut links: Vec<(usize, f64)> = (0..n_hidden)
            .map(|h| (INPUTS + h, gaussian(rng) * 2.0))
            .collect();
        for _ in 0..rng.gen_range(0..=2) {
            links.push((rng.gen_range(0..INPUTS), gaussian(rng)));
        }
        Self {
            hidden,
            output: Node {
                activation: Activation::Sigmoid,
                links,
            },
            frequency: rng.gen_range(0.8..3.0),
            envelope: rng.gen_range(1.5..4.0),
        }
    }

    /// Output in (0, 1) at a point of `[-1, 1]³`.
    pub fn eval(&self, p: [f64; 3], scratch: &mut Vec<f64>) -> f64 {
        let [x, y, z] = p.map(|c| c * self.frequency);
        scratch.clear();
        scratch.extend_from_slice(&[
            x,
            y,
            z,
            (x * x + y * y).sqrt(),
            (x * x + z * z).sqrt(),
            (y * y + z * z).sqrt(),
            (x * x + y * y + z * z).sqrt(),
            1.0,
        ]);
        for node in &self.hidden {
            let s: f64 = node.links.iter().map(|&(i, w)| scratch[i] * w).sum();
            scratch.push(node.activation.apply(s));
        }
        let s: f64 = self.output.links.iter().map(|&(i, w)| scratch[i] * w).sum();
        let r2 = p[0] * p[0] + p[1] * p[1] + p[2] * p[2];
        // The envelope subtracts more the farther from the centre: a bounded blob whose
        // surface the network modulates.
        sigmoid(s + self.envelope * (0.45 - r2))
    }

    /// Samples the network at the centres of an `n³` grid spanning `[-1, 1]³`, x fastest.
    pub fn sample_grid(&self, n: usize) -> Vec<f64> {
        let mut out = Vec::with_capacity(n * n * n);
        let mut scratch = Vec::with_capacity(INPUTS + self.hidden.len());
        let coord = |i: usize| -1.0 + (2.0 * i as f64 + 1.0) / n as f64;
        for k in 0..n {
            for j in 0..n {
                for i in 0..n {
                    out.push(self.eval([coord(i), coord(j), coord(k)], &mut scratch));
                }
            }
        }
        out
    }
}

/// Standard normal by Box–Muller (our own, so the stream is fixed by the seed alone).
pub fn gaussian<R: Rng + ?Sized>(rng: &mut R) -> f64 {
    let u1: f64 = rng.gen::<f64>().max(1e-300);
    let u2: f64 = rng.gen();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn same_seed_same_network_and_field() {
        let a = Cppn::random(&mut ChaCha8Rng::seed_from_u64(11));
        let b = Cppn::random(&mut ChaCha8Rng::seed_from_u64(11));
        let c = Cppn::random(&mut ChaCha8Rng::seed_from_u64(12));
        assert_eq!(a, b);
        assert_ne!(a, c);
        assert_eq!(a.sample_grid(8), b.sample_grid(8));
        assert_ne!(a.sample_grid(8), c.sample_grid(8));
        assert!(a.sample_grid(8).iter().all(|v| *v > 0.0 && *v < 1.0));
    }
}
