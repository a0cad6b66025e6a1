//! `inhand-fuzz`: the deterministic mutation fuzzer of every reader a user feeds (see the
//! library, `inhand_fuzz`), with per-target counters:
//! `cargo run --release -p inhand-fuzz -- --target all --seconds 120 --save-crashes DIR`.

use std::path::PathBuf;
use std::time::Duration;

use anyhow::{bail, Context};
use clap::Parser;
use inhand_fuzz::{fuzz_target, replay, Budget, FuzzOptions, Outcome, Target};

/// Fuzz every reader a user feeds (URDF, MJCF, meshes, configs, checkpoints, banks, cache)
/// with seeded mutations; counts inputs, errors, panics and data lost per target.
#[derive(Parser, Debug)]
#[command(name = "inhand-fuzz", version)]
pub struct FuzzArgs {
    /// Reader to fuzz: urdf, mjcf, mesh, config, checkpoint, bank, cache or all.
    #[arg(long, default_value = "all")]
    pub target: String,
    /// Wall time per target, s (with `all`, each target gets this much).
    #[arg(long, default_value_t = 10.0)]
    pub seconds: f64,
    /// Stop each target after this many inputs instead of after `--seconds`.
    #[arg(long)]
    pub inputs: Option<u64>,
    /// Seed of the mutation stream (a run is reproducible from target, seed and inputs).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Save the first panicking and the first data-losing input of each target here.
    #[arg(long)]
    pub save_crashes: Option<PathBuf>,
    /// Run one saved input of `--target` and print what it does.
    #[arg(long)]
    pub replay: Option<PathBuf>,
}

fn targets(name: &str) -> anyhow::Result<Vec<Target>> {
    if name == "all" {
        return Ok(Target::ALL.to_vec());
    }
    match Target::parse(name) {
        Some(t) => Ok(vec![t]),
        None => bail!(
            "unknown fuzz target `{name}`; valid: {}, all",
            Target::ALL.map(Target::name).join(", ")
        ),
    }
}

fn main() -> anyhow::Result<()> {
    env_logger::Builder::from_env(env_logger::Env::default().default_filter_or("info")).init();
    run(FuzzArgs::parse())
}

fn run(args: FuzzArgs) -> anyhow::Result<()> {
    let targets = targets(&args.target)?;
    // Readers warn about what they repair or skip; a fuzzer would print that for every input.
    log::set_max_level(log::LevelFilter::Error);
    let scratch = std::env::temp_dir().join(format!("inhand-fuzz-{}", std::process::id()));
    if let Some(path) = &args.replay {
        let [target] = targets[..] else {
            bail!("--replay needs one --target, not `all`");
        };
        let input = std::fs::read(path).with_context(|| format!("reading {}", path.display()))?;
        let outcome = replay(target, &input, &scratch).map_err(anyhow::Error::msg)?;
        let _ = std::fs::remove_dir_all(&scratch);
        println!("{target} {}: {outcome:?}", path.display());
        if matches!(outcome, Outcome::Panic(_) | Outcome::Lost(_)) {
            bail!("{} still fails", path.display());
        }
        return Ok(());
    }
    if !(args.seconds.is_finite() && args.seconds > 0.0 && args.seconds <= 1e6) {
        bail!("--seconds must lie in (0, 10⁶], not {}", args.seconds);
    }
    let budget = match args.inputs {
        Some(0) => bail!("--inputs must be ≥ 1"),
        Some(n) => Budget::Inputs(n),
        None => Budget::Time(Duration::from_secs_f64(args.seconds)),
    };
    let options = FuzzOptions {
        seed: args.seed,
        budget,
        save_crashes: args.save_crashes.clone(),
        scratch: scratch.clone(),
    };
    println!(
        "{:<11} {:>9} {:>8} {:>9} {:>6} {:>6} {:>9} {:>7} {:>10} {:>7}",
        "target",
        "inputs",
        "ok",
        "errors",
        "lost",
        "panics",
        "err-kinds",
        "corpus",
        "slowest-ms",
        "wall-s"
    );
    let mut failures = 0;
    for target in targets {
        let report = fuzz_target(target, &options).map_err(anyhow::Error::msg)?;
        let c = &report.counters;
        println!(
            "{:<11} {:>9} {:>8} {:>9} {:>6} {:>6} {:>9} {:>7} {:>10.2} {:>7.1}",
            target.name(),
            c.inputs,
            c.ok,
            c.errors,
            c.lost,
            c.panics,
            c.distinct_errors,
            c.corpus,
            c.slowest_s * 1e3,
            report.wall_s
        );
        for f in &report.findings {
            failures += 1;
            let saved = f
                .saved
                .as_ref()
                .map(|p| format!(" (saved to {})", p.display()))
                .unwrap_or_default();
            println!("  {target}: {:?}{saved}", f.outcome);
        }
    }
    let _ = std::fs::remove_dir_all(&scratch);
    if failures > 0 {
        bail!("{failures} failing input(s) found");
    }
    Ok(())
}
