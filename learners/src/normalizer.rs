//! Running mean and variance (Welford / Chan's parallel update, in f64) for observation and
//! value normalization. Saved in checkpoints; frozen at evaluation and in a DAgger teacher.

use serde::{Deserialize, Serialize};

/// Per-dimension running statistics of a stream of rows.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunningNorm {
    /// Running mean per dimension.
    pub mean: Vec<f64>,
    /// Population variance.
    pub var: Vec<f64>,
    /// Rows seen (a small prior count keeps the first update from dividing by zero).
    pub count: f64,
    /// Normalized values are clipped to `±clip` (0 = no clipping).
    pub clip: f32,
}

/// Variance floor, so constant inputs (e.g. the lifting task's goal fields) map to 0.
const MIN_VAR: f64 = 1e-8;

impl RunningNorm {
    /// Fresh statistics for `dim` dimensions (mean 0, variance 1), clipping at `±clip`.
    pub fn new(dim: usize, clip: f32) -> Self {
        Self {
            mean: vec![0.0; dim],
            var: vec![1.0; dim],
            count: 1e-4,
            clip,
        }
    }

    /// Number of dimensions.
    pub fn dim(&self) -> usize {
        self.mean.len()
    }

    /// Folds `rows` (`[n × dim]`, row-major) into the statistics.
    pub fn update(&mut self, rows: &[f32]) {
        let dim = self.dim();
        if dim == 0 || rows.len() < dim {
            return;
        }
        let n = (rows.len() / dim) as f64;
        let mut batch_mean = vec![0.0f64; dim];
        for row in rows.chunks_exact(dim) {
            for (m, &x) in batch_mean.iter_mut().zip(row) {
                *m += f64::from(x);
            }
        }
        batch_mean.iter_mut().for_each(|m| *m /= n);
        let mut batch_var = vec![0.0f64; dim];
        for row in rows.chunks_exact(dim) {
            for ((v, &x), m) in batch_var.iter_mut().zip(row).zip(&batch_mean) {
                let d = f64::from(x) - m;
                *v += d * d;
            }
        }
        batch_var.iter_mut().for_each(|v| *v /= n);
        self.fold(&batch_mean, &batch_var, n);
    }

    /// Chan's parallel update with a batch of `n` rows of mean `batch_mean` and population
    /// variance `batch_var`.
    fn fold(&mut self, batch_mean: &[f64], batch_var: &[f64], n: f64) {
        let total = self.count + n;
        for k in 0..self.dim() {
            let delta = batch_mean[k] - self.mean[k];
            let m2 = self.var[k] * self.count
                + batch_var[k] * n
                + delta * delta * self.count * n / total;
            self.mean[k] += delta * n / total;
            self.var[k] = m2 / total;
        }
        self.count = total;
    }

    /// The statistics of the rows folded in since `earlier`, an older state of these same
    /// statistics (a cluster worker's normalizer before its rollout): what another copy of
    /// `earlier` must [`merge`](Self::merge) to catch up. `None` when no rows were added or
    /// the two do not fit.
    pub fn since(&self, earlier: &RunningNorm) -> Option<RunningNorm> {
        let n = self.count - earlier.count;
        if n.is_nan() || n <= 0.0 || earlier.dim() != self.dim() {
            return None;
        }
        let (c0, c1) = (earlier.count, self.count);
        let mut mean = vec![0.0; self.dim()];
        let mut var = vec![0.0; self.dim()];
        for k in 0..self.dim() {
            mean[k] = (self.mean[k] * c1 - earlier.mean[k] * c0) / n;
            let delta = mean[k] - earlier.mean[k];
            let m2 = self.var[k] * c1 - earlier.var[k] * c0 - delta * delta * c0 * n / c1;
            var[k] = (m2 / n).max(0.0);
        }
        Some(RunningNorm {
            mean,
            var,
            count: n,
            clip: self.clip,
        })
    }

    /// Folds in the statistics of other rows (as if they had been [`update`](Self::update)d
    /// here as one batch).
    pub fn merge(&mut self, other: &RunningNorm) {
        if other.dim() == self.dim() && other.count > 0.0 {
            self.fold(&other.mean, &other.var, other.count);
        }
    }

    /// Normalizes rows in place: `clip((x − mean) / sqrt(var + ε))`.
    pub fn normalize(&self, rows: &mut [f32]) {
        let dim = self.dim();
        if dim == 0 {
            return;
        }
        let inv: Vec<f64> = self
            .var
            .iter()
            .map(|&v| 1.0 / (v.max(0.0) + MIN_VAR).sqrt())
            .collect();
        let clip = self.clip;
        for row in rows.chunks_exact_mut(dim) {
            for ((x, m), s) in row.iter_mut().zip(&self.mean).zip(&inv) {
                let z = ((f64::from(*x) - m) * s) as f32;
                *x = if clip > 0.0 { z.clamp(-clip, clip) } else { z };
            }
        }
    }

    /// Standard deviation of a 1-d statistic (value normalization).
    pub fn std1(&self) -> f32 {
        (self.var.first().copied().unwrap_or(1.0).max(0.0) + MIN_VAR).sqrt() as f32
    }

    /// Mean of a 1-d statistic.
    pub fn mean1(&self) -> f32 {
        self.mean.first().copied().unwrap_or(0.0) as f32
    }

    /// Rejects statistics that would corrupt inputs (a hand-edited or damaged checkpoint).
    pub fn check(&self, expected_dim: usize) -> Result<(), String> {
        if self.mean.len() != expected_dim || self.var.len() != expected_dim {
            return Err(format!(
                "normalizer has {} / {} entries, the network expects {expected_dim}",
                self.mean.len(),
                self.var.len()
            ));
        }
        let finite = self.mean.iter().chain(&self.var).all(|v| v.is_finite());
        if !finite || self.var.iter().any(|&v| v < 0.0) || self.count.is_nan() || self.count <= 0.0
        {
            return Err("normalizer statistics are not finite or negative".into());
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn batched_updates_match_the_two_pass_statistics() {
        // Two columns: 1..=100 and a constant.
        let rows: Vec<f32> = (1..=100).flat_map(|i| [i as f32, 3.0]).collect();
        let mut norm = RunningNorm::new(2, 0.0);
        for chunk in rows.chunks(2 * 7) {
            norm.update(chunk);
        }
        assert!((norm.mean[0] - 50.5).abs() < 1e-3, "{:?}", norm.mean);
        // Population variance of 1..=100 is (100² − 1) / 12.
        assert!((norm.var[0] - 833.25).abs() < 0.1, "{:?}", norm.var);
        assert!((norm.mean[1] - 3.0).abs() < 1e-4 && norm.var[1] < 1e-3);
        let mut x = vec![50.5f32, 3.0];
        norm.normalize(&mut x);
        assert!(x[0].abs() < 1e-3 && x[1].abs() < 1.0);
    }

    #[test]
    fn what_was_added_since_an_earlier_state_merges_into_another_copy() {
        let rows: Vec<f32> = (0..60).map(|i| ((i * 37) % 11) as f32 - 2.5).collect();
        let mut start = RunningNorm::new(2, 0.0);
        start.update(&rows[..20]);
        let mut worker = start.clone();
        worker.update(&rows[20..40]);
        worker.update(&rows[40..]);
        let added = worker.since(&start).expect("rows were added");
        assert!((added.count - 20.0).abs() < 1e-9);
        let mut learner = start.clone();
        learner.merge(&added);
        for k in 0..2 {
            assert!((learner.mean[k] - worker.mean[k]).abs() < 1e-9);
            assert!((learner.var[k] - worker.var[k]).abs() < 1e-9);
        }
        assert!(start.since(&start).is_none());
    }

    #[test]
    fn clipping_and_damaged_statistics() {
        let mut norm = RunningNorm::new(1, 5.0);
        norm.update(&[0.0, 0.0, 0.0, 1.0]);
        let mut x = vec![1e6f32];
        norm.normalize(&mut x);
        assert_eq!(x[0], 5.0);
        assert!(norm.check(1).is_ok());
        assert!(norm.check(2).is_err());
        norm.var[0] = f64::NAN;
        assert!(norm.check(1).is_err());
    }
}
