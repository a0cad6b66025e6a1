//! `inhand plot`: a run's learning curve from its `metrics.csv`.

use std::path::PathBuf;

use anyhow::Context;
use clap::Args;

#[derive(Args, Clone, Debug)]
pub struct PlotArgs {
    /// Run directory (holds `metrics.csv`).
    pub run: PathBuf,
    /// Output PNG (default: `RUN/learning_curve.png`).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Title (default: the run directory's name).
    #[arg(long)]
    pub title: Option<String>,
}

/// `inhand plot`: the learning curve of a run from its metrics.
pub fn plot(args: PlotArgs) -> anyhow::Result<()> {
    let csv = args.run.join("metrics.csv");
    let log = inhand_learners::metrics::MetricsLog::read(&csv)
        .with_context(|| format!("reading {}", csv.display()))?;
    let out = args
        .out
        .unwrap_or_else(|| args.run.join("learning_curve.png"));
    let title = args.title.unwrap_or_else(|| {
        args.run
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default()
    });
    inhand_learners::plot::plot_learning_curve(log.rows(), log.extra_names(), &title, &out)?;
    println!("{} ({} updates)", out.display(), log.rows().len());
    Ok(())
}
