//! Metrics: one CSV row per update (the learning-curve PNG is drawn by [`crate::plot`]).

use std::io::Write;
use std::path::{Path, PathBuf};

use crate::error::{LearnError, Result};

/// One logged update.
#[derive(Clone, Debug, PartialEq)]
pub struct MetricsRow {
    /// Updates done after this one (continues across resumes).
    pub update: u64,
    /// Environment steps after the update.
    pub env_steps: u64,
    /// Wall time since the run started, s.
    pub wall_s: f64,
    /// Environment steps per second over this update.
    pub env_steps_per_s: f64,
    /// Mean return of the episodes that finished in this update (NaN if none).
    pub mean_return: f64,
    /// Fraction of the episodes finished in this update that succeeded.
    pub success_rate: f64,
    /// Episodes that finished in this update.
    pub episodes: usize,
    /// Learner-specific values (PPO losses, DAgger KL), in the order of `extra_names`.
    pub extra: Vec<f64>,
}

/// Appends rows to `metrics.csv` (created with a header; resumed runs append).
pub struct MetricsLog {
    path: PathBuf,
    extra_names: Vec<String>,
    rows: Vec<MetricsRow>,
}

const HEADER: &str = "update,env_steps,wall_s,env_steps_per_s,mean_return,success_rate,episodes";

impl MetricsLog {
    /// Opens `path` for appending (its rows are read back) or creates it with a header of the
    /// base columns and `extra_names`.
    pub fn open(path: &Path, extra_names: &[&str]) -> Result<Self> {
        let mut log = Self {
            path: path.to_path_buf(),
            extra_names: extra_names.iter().map(|s| s.to_string()).collect(),
            rows: Vec::new(),
        };
        if path.is_file() {
            repair_torn_tail(path)?;
            log.rows = read_rows(path)?;
        } else {
            if let Some(parent) = path.parent() {
                std::fs::create_dir_all(parent).map_err(|e| LearnError::io(parent, e))?;
            }
            let mut header = HEADER.to_string();
            for n in &log.extra_names {
                header.push(',');
                header.push_str(n);
            }
            header.push('\n');
            inhand_core::atomic_file::write(path, header.as_bytes())
                .map_err(|e| LearnError::io(path, e))?;
        }
        Ok(log)
    }

    /// Reads an existing `metrics.csv` (column names from its header).
    pub fn read(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|e| LearnError::io(path, e))?;
        let header = text.lines().next().unwrap_or_default();
        if !header.starts_with(HEADER) {
            return Err(LearnError::Config(format!(
                "{} is not a metrics file (header `{header}`)",
                path.display()
            )));
        }
        let extra_names = header[HEADER.len()..]
            .split(',')
            .filter(|n| !n.is_empty())
            .map(str::to_string)
            .collect();
        Ok(Self {
            path: path.to_path_buf(),
            extra_names,
            rows: read_rows(path)?,
        })
    }

    /// Rows logged so far (including those read back).
    pub fn rows(&self) -> &[MetricsRow] {
        &self.rows
    }

    /// Names of the learner- and task-specific columns, in the order of `MetricsRow::extra`.
    pub fn extra_names(&self) -> &[String] {
        &self.extra_names
    }

    /// Drops rows after `update` (a resumed run restarts from its checkpoint).
    pub fn truncate_after(&mut self, update: u64) -> Result<()> {
        if self.rows.iter().any(|r| r.update > update) {
            self.rows.retain(|r| r.update <= update);
            let mut text =
                std::fs::read_to_string(&self.path).map_err(|e| LearnError::io(&self.path, e))?;
            let keep: Vec<&str> = text
                .lines()
                .enumerate()
                .filter(|(i, l)| {
                    *i == 0
                        || l.split(',')
                            .next()
                            .and_then(|u| u.parse::<u64>().ok())
                            .is_some_and(|u| u <= update)
                })
                .map(|(_, l)| l)
                .collect();
            text = keep.join("\n") + "\n";
            inhand_core::atomic_file::write(&self.path, text.as_bytes())
                .map_err(|e| LearnError::io(&self.path, e))?;
        }
        Ok(())
    }

    /// Appends one row to the file and to `rows`.
    pub fn append(&mut self, row: MetricsRow) -> Result<()> {
        let mut line = format!(
            "{},{},{:.3},{:.1},{},{},{}",
            row.update,
            row.env_steps,
            row.wall_s,
            row.env_steps_per_s,
            row.mean_return,
            row.success_rate,
            row.episodes
        );
        for v in &row.extra {
            line.push_str(&format!(",{v}"));
        }
        line.push('\n');
        let mut f = std::fs::OpenOptions::new()
            .append(true)
            .open(&self.path)
            .map_err(|e| LearnError::io(&self.path, e))?;
        f.write_all(line.as_bytes())
            .map_err(|e| LearnError::io(&self.path, e))?;
        self.rows.push(row);
        Ok(())
    }
}

/// Cuts a last line without its newline (a crash mid-append), so the next row starts a line
/// of its own; the lost fragment is logged. Rewritten atomically.
fn repair_torn_tail(path: &Path) -> Result<()> {
    let text = std::fs::read_to_string(path).map_err(|e| LearnError::io(path, e))?;
    if text.is_empty() || text.ends_with('\n') {
        return Ok(());
    }
    let keep = text.rfind('\n').map_or(0, |i| i + 1);
    if keep == 0 {
        return Err(LearnError::Config(format!(
            "{} has no complete header line; move it away to start a new log",
            path.display()
        )));
    }
    log::warn!(
        "{}: dropped a torn last line (a crash mid-write): `{}`",
        path.display(),
        &text[keep..]
    );
    inhand_core::atomic_file::write(path, &text.as_bytes()[..keep])
        .map_err(|e| LearnError::io(path, e))
}

fn read_rows(path: &Path) -> Result<Vec<MetricsRow>> {
    let text = std::fs::read_to_string(path).map_err(|e| LearnError::io(path, e))?;
    let mut rows = Vec::new();
    for line in text.lines().skip(1) {
        let f: Vec<f64> = line
            .split(',')
            .map(|v| v.trim().parse::<f64>().unwrap_or(f64::NAN))
            .collect();
        if f.len() < 7 || !f[0].is_finite() {
            continue;
        }
        rows.push(MetricsRow {
            update: f[0] as u64,
            env_steps: f[1] as u64,
            wall_s: f[2],
            env_steps_per_s: f[3],
            mean_return: f[4],
            success_rate: f[5],
            episodes: f[6] as usize,
            extra: f[7..].to_vec(),
        });
    }
    Ok(rows)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_round_trip_and_png() {
        let dir = std::env::temp_dir().join(format!("inhand-metrics-{}", std::process::id()));
        let csv = dir.join("metrics.csv");
        let mut log = MetricsLog::open(&csv, &["kl"]).unwrap();
        for u in 1..=4u64 {
            log.append(MetricsRow {
                update: u,
                env_steps: u * 100,
                wall_s: u as f64,
                env_steps_per_s: 100.0,
                mean_return: -1000.0 + 200.0 * u as f64,
                success_rate: 0.25 * u as f64,
                episodes: 3,
                extra: vec![0.5],
            })
            .unwrap();
        }
        let mut again = MetricsLog::open(&csv, &["kl"]).unwrap();
        assert_eq!(again.rows(), log.rows());
        again.truncate_after(2).unwrap();
        assert_eq!(MetricsLog::open(&csv, &["kl"]).unwrap().rows().len(), 2);
        let png = dir.join("curve.png");
        crate::plot::plot_learning_curve(log.rows(), log.extra_names(), "test", &png).unwrap();
        let img = image::open(&png).unwrap().to_rgb8();
        // Two panels (return, success): no final-error column in this log.
        assert_eq!(
            img.dimensions(),
            (crate::plot::WIDTH, 2 * crate::plot::PANEL_HEIGHT + 50)
        );
        // The smoothed return curve is drawn in its colour.
        assert!(img.pixels().any(|p| p.0 == [30, 80, 200]));
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn a_torn_last_line_is_cut_before_the_next_row() {
        let dir = std::env::temp_dir().join(format!("inhand-metrics-torn-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let csv = dir.join("metrics.csv");
        std::fs::write(
            &csv,
            format!("{HEADER},kl\n1,100,1.0,100.0,5,0.5,2,0.1\n2,200,2.0,10"),
        )
        .unwrap();
        let mut log = MetricsLog::open(&csv, &["kl"]).unwrap();
        assert_eq!(log.rows().len(), 1);
        log.append(MetricsRow {
            update: 2,
            env_steps: 200,
            wall_s: 2.0,
            env_steps_per_s: 100.0,
            mean_return: 6.0,
            success_rate: 0.5,
            episodes: 2,
            extra: vec![0.2],
        })
        .unwrap();
        let again = MetricsLog::read(&csv).unwrap();
        assert_eq!(again.rows().len(), 2);
        assert_eq!(again.rows()[1].extra, vec![0.2]);
        assert_eq!(std::fs::read_to_string(&csv).unwrap().lines().count(), 3);
        std::fs::remove_dir_all(&dir).ok();
    }
}
