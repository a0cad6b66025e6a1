//! Metrics: one CSV row per update and a PNG learning curve drawn pixel by pixel (axes, grid,
//! tick labels in a built-in 3×5 digit font, mean return in blue, success rate in green on a
//! [0, 1] right-hand scale).

use std::io::Write;
use std::path::{Path, PathBuf};

use image::{Rgb, RgbImage};

use crate::error::{LearnError, Result};

/// One logged update.
#[derive(Clone, Debug, PartialEq)]
pub struct MetricsRow {
    pub update: u64,
    pub env_steps: u64,
    pub wall_s: f64,
    pub env_steps_per_s: f64,
    /// Mean return of the episodes that finished in this update (NaN if none).
    pub mean_return: f64,
    pub success_rate: f64,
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
    pub fn open(path: &Path, extra_names: &[&str]) -> Result<Self> {
        let mut log = Self {
            path: path.to_path_buf(),
            extra_names: extra_names.iter().map(|s| s.to_string()).collect(),
            rows: Vec::new(),
        };
        if path.is_file() {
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
            std::fs::write(path, header).map_err(|e| LearnError::io(path, e))?;
        }
        Ok(log)
    }

    pub fn rows(&self) -> &[MetricsRow] {
        &self.rows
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
            let tmp = self.path.with_extension("csv.tmp");
            std::fs::write(&tmp, text).map_err(|e| LearnError::io(&tmp, e))?;
            std::fs::rename(&tmp, &self.path).map_err(|e| LearnError::io(&self.path, e))?;
        }
        Ok(())
    }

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

const W: u32 = 900;
const H: u32 = 540;
const LEFT: u32 = 90;
const RIGHT: u32 = 60;
const TOP: u32 = 30;
const BOTTOM: u32 = 60;

/// 3×5 glyphs: rows top to bottom, 3 bits each (MSB = left).
fn glyph(c: char) -> Option<[u8; 5]> {
    Some(match c {
        '0' => [7, 5, 5, 5, 7],
        '1' => [2, 6, 2, 2, 7],
        '2' => [7, 1, 7, 4, 7],
        '3' => [7, 1, 7, 1, 7],
        '4' => [5, 5, 7, 1, 1],
        '5' => [7, 4, 7, 1, 7],
        '6' => [7, 4, 7, 5, 7],
        '7' => [7, 1, 1, 1, 1],
        '8' => [7, 5, 7, 5, 7],
        '9' => [7, 5, 7, 1, 7],
        '-' => [0, 0, 7, 0, 0],
        '.' => [0, 0, 0, 0, 2],
        'k' => [4, 5, 6, 5, 5],
        'M' => [5, 7, 7, 5, 5],
        _ => return None,
    })
}

fn put(img: &mut RgbImage, x: i64, y: i64, color: Rgb<u8>) {
    if x >= 0 && y >= 0 && (x as u32) < img.width() && (y as u32) < img.height() {
        img.put_pixel(x as u32, y as u32, color);
    }
}

fn text(img: &mut RgbImage, s: &str, x: i64, y: i64, color: Rgb<u8>) {
    const SCALE: i64 = 2;
    for (i, c) in s.chars().enumerate() {
        let Some(g) = glyph(c) else { continue };
        for (row, bits) in g.iter().enumerate() {
            for col in 0..3 {
                if bits & (4 >> col) != 0 {
                    for dy in 0..SCALE {
                        for dx in 0..SCALE {
                            put(
                                img,
                                x + (i as i64 * 4 + col) * SCALE + dx,
                                y + row as i64 * SCALE + dy,
                                color,
                            );
                        }
                    }
                }
            }
        }
    }
}

fn line(img: &mut RgbImage, (x0, y0): (f64, f64), (x1, y1): (f64, f64), color: Rgb<u8>) {
    let steps = ((x1 - x0).abs().max((y1 - y0).abs()).ceil() as usize).max(1);
    for s in 0..=steps {
        let t = s as f64 / steps as f64;
        let (x, y) = (x0 + t * (x1 - x0), y0 + t * (y1 - y0));
        put(img, x.round() as i64, y.round() as i64, color);
        put(img, x.round() as i64, y.round() as i64 + 1, color);
    }
}

fn label(v: f64) -> String {
    let a = v.abs();
    if a >= 1e6 {
        format!("{:.1}M", v / 1e6)
    } else if a >= 1e4 {
        format!("{:.0}k", v / 1e3)
    } else if a >= 100.0 || v == v.round() {
        format!("{v:.0}")
    } else {
        format!("{v:.2}")
    }
}

/// Draws return (left axis) and success rate (right axis, [0, 1]) over environment steps.
pub fn plot_learning_curve(rows: &[MetricsRow], path: &Path) -> Result<()> {
    let mut img = RgbImage::from_pixel(W, H, Rgb([255, 255, 255]));
    let pts: Vec<&MetricsRow> = rows.iter().filter(|r| r.mean_return.is_finite()).collect();
    let (x_max, mut y_min, mut y_max) = pts.iter().fold(
        (1.0f64, f64::INFINITY, f64::NEG_INFINITY),
        |(xm, lo, hi), r| {
            (
                xm.max(r.env_steps as f64),
                lo.min(r.mean_return),
                hi.max(r.mean_return),
            )
        },
    );
    if !y_min.is_finite() {
        (y_min, y_max) = (0.0, 1.0);
    }
    if y_max - y_min < 1e-9 {
        y_max += 0.5;
        y_min -= 0.5;
    }
    let (pw, ph) = ((W - LEFT - RIGHT) as f64, (H - TOP - BOTTOM) as f64);
    let sx = |x: f64| LEFT as f64 + x / x_max * pw;
    let sy = |y: f64| TOP as f64 + (1.0 - (y - y_min) / (y_max - y_min)) * ph;
    let grid = Rgb([225, 225, 225]);
    let ink = Rgb([40, 40, 40]);
    for k in 0..=5 {
        let f = k as f64 / 5.0;
        let (gx, gy) = (LEFT as f64 + f * pw, TOP as f64 + f * ph);
        line(&mut img, (gx, TOP as f64), (gx, TOP as f64 + ph), grid);
        line(&mut img, (LEFT as f64, gy), (LEFT as f64 + pw, gy), grid);
        text(
            &mut img,
            &label(f * x_max),
            gx as i64 - 12,
            (TOP as f64 + ph) as i64 + 10,
            ink,
        );
        text(
            &mut img,
            &label(y_max - f * (y_max - y_min)),
            8,
            gy as i64 - 5,
            ink,
        );
        text(
            &mut img,
            &label(1.0 - f),
            (LEFT as f64 + pw) as i64 + 8,
            gy as i64 - 5,
            Rgb([30, 140, 60]),
        );
    }
    line(
        &mut img,
        (LEFT as f64, TOP as f64),
        (LEFT as f64, TOP as f64 + ph),
        ink,
    );
    line(
        &mut img,
        (LEFT as f64, TOP as f64 + ph),
        (LEFT as f64 + pw, TOP as f64 + ph),
        ink,
    );
    line(
        &mut img,
        (LEFT as f64 + pw, TOP as f64),
        (LEFT as f64 + pw, TOP as f64 + ph),
        ink,
    );
    for w in pts.windows(2) {
        let (a, b) = (w[0], w[1]);
        line(
            &mut img,
            (sx(a.env_steps as f64), sy(a.mean_return)),
            (sx(b.env_steps as f64), sy(b.mean_return)),
            Rgb([30, 80, 200]),
        );
        let sr = |v: f64| TOP as f64 + (1.0 - v.clamp(0.0, 1.0)) * ph;
        line(
            &mut img,
            (sx(a.env_steps as f64), sr(a.success_rate)),
            (sx(b.env_steps as f64), sr(b.success_rate)),
            Rgb([30, 140, 60]),
        );
    }
    let tmp = path.with_extension("png.tmp");
    img.save_with_format(&tmp, image::ImageFormat::Png)
        .map_err(|e| LearnError::Config(format!("writing {}: {e}", tmp.display())))?;
    std::fs::rename(&tmp, path).map_err(|e| LearnError::io(path, e))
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
        plot_learning_curve(log.rows(), &png).unwrap();
        let img = image::open(&png).unwrap().to_rgb8();
        assert_eq!(img.dimensions(), (W, H));
        // The return curve is drawn: some pixels are blue.
        assert!(img.pixels().any(|p| *p == Rgb([30, 80, 200])));
        std::fs::remove_dir_all(&dir).ok();
    }
}
