//! The `inhand` command line. Each subcommand lives in `cli/<topic>.rs`.

use clap::{Parser, Subcommand};
use inhand::cli;

/// Engine-independent in-hand object reorientation: simulate, compare engines, train, evaluate.
#[derive(Parser)]
#[command(name = "inhand", version)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Export a scene as MJCF or URDF text.
    Export(cli::sim::ExportArgs),
    /// Run one scene with the same scripted actions on both engines and report deviations.
    Compare(cli::sim::CompareArgs),
    /// Physics throughput per backend (1 and N threads; MuJoCo also vs raw mj_step).
    Bench(cli::sim::BenchArgs),
    /// Generate, inspect and render object sets.
    Objects(cli::objects::ObjectsArgs),
    /// Initial-state banks for the in-air task (`bank seed`, `bank show`).
    Bank(cli::tasks::BankArgs),
    /// Full environment steps/s per backend against raw physics on the same scenes.
    BenchEnv(cli::tasks::BenchEnvArgs),
    /// The throughput table of docs/benchmarks.md as Markdown: physics and full env steps/s per backend and
    /// task, MuJoCo against bare mj_step, 1 → 2 thread scaling.
    BenchTable(cli::bench_table::BenchTableArgs),
    /// Train a teacher with PPO (progress bar, metrics.csv, checkpoints, learning_curve.png).
    Train(cli::learn::TrainArgs),
    /// Distil a teacher checkpoint into a student with online DAgger.
    Distill(cli::distill::DistillArgs),
    /// Evaluate a checkpoint (mean actions) or a random baseline: success mean ± std over seeds,
    /// overall and per object (CSV), at one or more success thresholds.
    Eval(cli::eval::EvalArgs),
    /// The results tables of policies/README.md and README.md, generated from the evaluation
    /// records (`eval_*.json`) in each policy folder; `--check` only compares.
    PoliciesTable(cli::policies_table::PoliciesTableArgs),
    /// The `[task]` key table of docs/tasks.md: its paper and default columns generated from
    /// the task configurations; `--check` only compares.
    TaskKeys(cli::task_keys::TaskKeysArgs),
    /// Draw a run's learning curve from its metrics.csv (also for runs still going or stopped).
    Plot(cli::plot::PlotArgs),
    /// PNGs of a task's initial state as the paper's two RGBD cameras see it (RGB and depth),
    /// and of the point cloud and voxels built from them, on any compiled backend.
    Render(cli::render::RenderArgs),
}

fn main() -> anyhow::Result<()> {
    env_logger::Builder::from_env(env_logger::Env::default().default_filter_or("info,mujoco=warn"))
        .init();
    let command = Cli::parse().command;
    let stoppable = match &command {
        Command::Train(_) | Command::Distill(_) | Command::Eval(_) => {
            cli::signals::install();
            true
        }
        _ => false,
    };
    let result = dispatch(command);
    if stoppable && cli::signals::stopped() {
        // The run directory's lock was released when the command returned.
        if let Err(e) = &result {
            eprintln!("Error: {e:?}");
        }
        eprintln!(
            "stopped by a signal; what was done is saved (train/distill: the final checkpoint, continue with the same command and --resume); exit status {}",
            cli::signals::STOPPED_EXIT_CODE
        );
        std::process::exit(cli::signals::STOPPED_EXIT_CODE);
    }
    result
}

fn dispatch(command: Command) -> anyhow::Result<()> {
    match command {
        Command::Export(args) => cli::sim::export(args),
        Command::Compare(args) => cli::sim::compare(args),
        Command::Bench(args) => cli::sim::bench(args),
        Command::Objects(args) => cli::objects::run(args),
        Command::Bank(args) => cli::tasks::bank(args),
        Command::BenchEnv(args) => cli::tasks::bench_env(args),
        Command::BenchTable(args) => cli::bench_table::bench_table(args),
        Command::Train(args) => cli::learn::train(args),
        Command::Distill(args) => cli::distill::distill(args),
        Command::Eval(args) => cli::eval::eval(args),
        Command::PoliciesTable(args) => cli::policies_table::policies_table(args),
        Command::TaskKeys(args) => cli::task_keys::task_keys(args),
        Command::Plot(args) => cli::plot::plot(args),
        Command::Render(args) => cli::render::render(args),
    }
}
