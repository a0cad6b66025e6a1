//! The learning-curve PNG (plotters): stacked panels over environment steps, each with a
//! title, axis labels, a legend, the raw per-update values faint and an exponential moving
//! average bold.
//!
//! - mean episode return;
//! - success rate of the training episodes (and the goal curriculum's rolling success, and its
//!   success threshold, when the run logged them);
//! - the mean orientation error at episode end, next to the level of uniform random goals
//!   (π/2 + 2/π ≈ 2.21 rad), when the task reports one.
//!
//! Text needs a TrueType font: the first of `$INHAND_FONT` and the usual system DejaVu Sans /
//! Liberation Sans / Arial paths that exists. Without one the panels are drawn without text
//! and a warning says so.

use std::path::Path;
use std::sync::OnceLock;

use plotters::prelude::*;

use crate::error::{LearnError, Result};
use crate::metrics::MetricsRow;

/// Picture width, pixels.
pub const WIDTH: u32 = 1000;
/// Height of each panel, pixels.
pub const PANEL_HEIGHT: u32 = 300;

/// Mean rotation distance of a uniform random goal from a given orientation, rad.
const RANDOM_GOAL_ERROR_RAD: f64 = std::f64::consts::FRAC_PI_2 + std::f64::consts::FRAC_2_PI;

const FONT_FAMILY: &str = "inhand-sans";

/// Registers a system font once; false when none was found.
fn font_available() -> bool {
    static FOUND: OnceLock<bool> = OnceLock::new();
    *FOUND.get_or_init(|| {
        let mut candidates: Vec<std::path::PathBuf> = std::env::var_os("INHAND_FONT")
            .map(Into::into)
            .into_iter()
            .collect();
        candidates.extend(
            [
                "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
                "/usr/share/fonts/TTF/DejaVuSans.ttf",
                "/usr/share/fonts/dejavu/DejaVuSans.ttf",
                "/usr/share/fonts/truetype/liberation/LiberationSans-Regular.ttf",
                "/Library/Fonts/Arial.ttf",
                "C:\\Windows\\Fonts\\arial.ttf",
            ]
            .map(Into::into),
        );
        for path in candidates {
            if let Ok(bytes) = std::fs::read(&path) {
                // The font table wants 'static data: one font per process, kept for its life.
                let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
                if plotters::style::register_font(FONT_FAMILY, FontStyle::Normal, bytes).is_ok() {
                    return true;
                }
            }
        }
        log::warn!("no TrueType font found (set INHAND_FONT): learning curve drawn without text");
        false
    })
}

/// Exponential moving average over the finite values (NaN where nothing finite came yet).
fn smoothed(values: &[f64], alpha: f64) -> Vec<f64> {
    let mut ema = f64::NAN;
    values
        .iter()
        .map(|&v| {
            if v.is_finite() {
                ema = if ema.is_finite() {
                    alpha * v + (1.0 - alpha) * ema
                } else {
                    v
                };
            }
            ema
        })
        .collect()
}

/// One line of a panel.
struct Series {
    label: &'static str,
    color: RGBColor,
    values: Vec<f64>,
    /// Draw the raw values faintly under the smoothed line.
    show_raw: bool,
}

struct Panel {
    title: &'static str,
    y_label: &'static str,
    series: Vec<Series>,
    /// Horizontal reference line `(value, label)`.
    reference: Option<(f64, &'static str)>,
}

fn column(rows: &[MetricsRow], names: &[String], name: &str) -> Option<Vec<f64>> {
    let k = names.iter().position(|n| n == name)?;
    let values: Vec<f64> = rows
        .iter()
        .map(|r| r.extra.get(k).copied().unwrap_or(f64::NAN))
        .collect();
    values.iter().any(|v| v.is_finite()).then_some(values)
}

fn panels(rows: &[MetricsRow], names: &[String]) -> Vec<Panel> {
    let mut out = vec![Panel {
        title: "Mean episode return",
        y_label: "return",
        series: vec![Series {
            label: "episodes ending in the update",
            color: RGBColor(30, 80, 200),
            values: rows.iter().map(|r| r.mean_return).collect(),
            show_raw: true,
        }],
        reference: None,
    }];
    let mut success = vec![Series {
        label: "training success rate",
        color: RGBColor(30, 140, 60),
        values: rows.iter().map(|r| r.success_rate).collect(),
        show_raw: true,
    }];
    if let Some(v) = column(rows, names, "curriculum_success") {
        success.push(Series {
            label: "curriculum rolling success",
            color: RGBColor(230, 120, 20),
            values: v,
            show_raw: false,
        });
    }
    if let Some(v) = column(rows, names, "success_threshold_rad") {
        success.push(Series {
            label: "success threshold (rad)",
            color: RGBColor(120, 120, 120),
            values: v,
            show_raw: false,
        });
    }
    out.push(Panel {
        title: "Success",
        y_label: "rate",
        series: success,
        reference: None,
    });
    // Distillation runs: how far the student's action distribution is from the teacher's.
    if let Some(v) = column(rows, names, "kl_teacher_student") {
        out.push(Panel {
            title: "KL(teacher ‖ student) on the student's own rollouts",
            y_label: "nats (sum over action dims)",
            series: vec![Series {
                label: "mean over the update's samples",
                color: RGBColor(120, 40, 160),
                values: v,
                show_raw: true,
            }],
            reference: None,
        });
    }
    if let Some(v) = column(rows, names, "final_error") {
        out.push(Panel {
            title: "Orientation error at episode end",
            y_label: "rad",
            series: vec![Series {
                label: "mean over the update's episodes",
                color: RGBColor(170, 40, 40),
                values: v,
                show_raw: true,
            }],
            reference: Some((RANDOM_GOAL_ERROR_RAD, "uniform random goal (2.21 rad)")),
        });
    }
    out
}

fn draw_error<E: std::error::Error>(e: E) -> LearnError {
    LearnError::Config(format!("drawing the learning curve: {e}"))
}

/// Draws the learning curve of `rows` (columns of `extra` named by `extra_names`) into a PNG,
/// written atomically.
pub fn plot_learning_curve(
    rows: &[MetricsRow],
    extra_names: &[String],
    title: &str,
    path: &Path,
) -> Result<()> {
    let panels = panels(rows, extra_names);
    let height = PANEL_HEIGHT * panels.len() as u32 + 50;
    let mut buffer = vec![255u8; (WIDTH * height * 3) as usize];
    let with_text = font_available();
    {
        let root = BitMapBackend::with_buffer(&mut buffer, (WIDTH, height)).into_drawing_area();
        root.fill(&WHITE).map_err(draw_error)?;
        let body = if with_text {
            root.titled(
                &format!("inhand training — {title}"),
                (FONT_FAMILY, 26).into_font(),
            )
            .map_err(draw_error)?
        } else {
            root.margin(50, 0, 0, 0)
        };
        let areas = body.split_evenly((panels.len(), 1));
        let x_max = rows
            .iter()
            .map(|r| r.env_steps as f64 / 1e6)
            .fold(1e-6, f64::max);
        let steps: Vec<f64> = rows.iter().map(|r| r.env_steps as f64 / 1e6).collect();
        for (panel, area) in panels.iter().zip(areas.iter()) {
            draw_panel(panel, area, &steps, x_max, with_text)?;
        }
        root.present().map_err(draw_error)?;
    }
    let image = image::RgbImage::from_raw(WIDTH, height, buffer)
        .ok_or_else(|| LearnError::Config("learning-curve buffer has the wrong size".into()))?;
    let mut png = std::io::Cursor::new(Vec::new());
    image
        .write_to(&mut png, image::ImageFormat::Png)
        .map_err(|e| LearnError::Config(format!("encoding {}: {e}", path.display())))?;
    inhand_core::atomic_file::write(path, png.get_ref()).map_err(|e| LearnError::io(path, e))
}

fn draw_panel<DB: DrawingBackend>(
    panel: &Panel,
    area: &DrawingArea<DB, plotters::coord::Shift>,
    steps: &[f64],
    x_max: f64,
    with_text: bool,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let finite = panel
        .series
        .iter()
        .flat_map(|s| s.values.iter().copied())
        .chain(panel.reference.map(|r| r.0))
        .filter(|v| v.is_finite());
    let (mut lo, mut hi) = finite.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
        (a.min(v), b.max(v))
    });
    if !lo.is_finite() {
        (lo, hi) = (0.0, 1.0);
    }
    if hi - lo < 1e-9 {
        (lo, hi) = (lo - 0.5, hi + 0.5);
    }
    let pad = 0.05 * (hi - lo);
    let mut builder = ChartBuilder::on(area);
    builder.margin(12);
    if with_text {
        builder
            .caption(panel.title, (FONT_FAMILY, 18).into_font())
            .x_label_area_size(36)
            .y_label_area_size(64);
    }
    let mut chart = builder
        .build_cartesian_2d(0.0..x_max, (lo - pad)..(hi + pad))
        .map_err(draw_error)?;
    let mut mesh = chart.configure_mesh();
    mesh.light_line_style(RGBColor(235, 235, 235));
    if with_text {
        mesh.x_desc("environment steps (millions)")
            .y_desc(panel.y_label)
            .label_style((FONT_FAMILY, 13).into_font());
    } else {
        mesh.disable_x_axis().disable_y_axis();
    }
    mesh.draw().map_err(draw_error)?;
    for s in &panel.series {
        if s.show_raw {
            let faint = s.color.mix(0.25);
            chart
                .draw_series(LineSeries::new(
                    steps
                        .iter()
                        .zip(&s.values)
                        .filter(|(_, v)| v.is_finite())
                        .map(|(&x, &y)| (x, y)),
                    faint.stroke_width(1),
                ))
                .map_err(draw_error)?;
        }
        let smooth = if s.show_raw {
            smoothed(&s.values, 0.05)
        } else {
            s.values.clone()
        };
        let color = s.color;
        let drawn = chart
            .draw_series(LineSeries::new(
                steps
                    .iter()
                    .zip(&smooth)
                    .filter(|(_, v)| v.is_finite())
                    .map(|(&x, &y)| (x, y)),
                color.stroke_width(2),
            ))
            .map_err(draw_error)?;
        if with_text {
            drawn.label(s.label).legend(move |(x, y)| {
                PathElement::new([(x, y), (x + 18, y)], color.stroke_width(2))
            });
        }
    }
    if let Some((value, label)) = panel.reference {
        let grey = RGBColor(90, 90, 90);
        let drawn = chart
            .draw_series(DashedLineSeries::new(
                [(0.0, value), (x_max, value)],
                6,
                4,
                grey.stroke_width(1),
            ))
            .map_err(draw_error)?;
        if with_text {
            drawn.label(label).legend(move |(x, y)| {
                PathElement::new([(x, y), (x + 18, y)], grey.stroke_width(1))
            });
        }
    }
    if with_text {
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperLeft)
            .background_style(WHITE.mix(0.85))
            .border_style(RGBColor(200, 200, 200))
            .label_font((FONT_FAMILY, 13).into_font())
            .draw()
            .map_err(draw_error)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn moving_average_skips_gaps() {
        let s = smoothed(&[f64::NAN, 1.0, f64::NAN, 3.0], 0.5);
        assert!(s[0].is_nan());
        assert_eq!(&s[1..], &[1.0, 1.0, 2.0]);
    }
}
