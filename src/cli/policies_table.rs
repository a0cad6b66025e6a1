//! `inhand policies-table`: the results tables of `policies/README.md` and `README.md`,
//! generated from the evaluation records (`eval_*.json`, written by `inhand eval` beside its
//! CSVs) in each policy folder, so that no table states a number no CSV holds. `--check` fails
//! when a file's table differs from what the records give (a test runs it).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::{bail, Context};
use clap::Args;

use super::eval::EvalRecord;
use super::marked_block::with_block;

/// Marks the start of a generated table in a Markdown file.
pub const TABLE_BEGIN: &str = "<!-- results-table:begin -->";
/// Marks its end.
pub const TABLE_END: &str = "<!-- results-table:end -->";

#[derive(Args, Clone, Debug)]
pub struct PoliciesTableArgs {
    /// The folder of policy folders.
    #[arg(long, default_value = "policies")]
    pub dir: PathBuf,
    /// Markdown files whose table (between the results-table markers) is rewritten.
    #[arg(long = "file", default_values = ["policies/README.md", "README.md"])]
    pub files: Vec<PathBuf>,
    /// Only compare: fail, naming the file, if a table is not what the records give.
    #[arg(long)]
    pub check: bool,
}

/// The paper's success rate at θ̄ = 0.1 for a task on EGAD objects, where it reports one
/// (no randomization; Tables 5, 6 and 8 and §4.3 of the paper).
fn paper_figure(task: &str) -> Option<&'static str> {
    let kind = task.split('@').next()?;
    let egad = task.contains("egad");
    match (kind, egad) {
        ("up", true) => Some("0.926 (MLP), 0.960 (RNN)"),
        ("down-table", true) => Some("0.953 (MLP)"),
        ("down-air", true) => Some("0.843 (MLP)"),
        ("lift", _) => Some("0.978 (EGAD)"),
        _ => None,
    }
}

/// The rows of one policy: its evaluations grouped by everything but the threshold.
#[derive(Default)]
struct Row {
    checkpoint: Vec<(f64, EvalRecord)>,
    random: Vec<(f64, EvalRecord)>,
}

type RowKey = (String, String, String, String, String);

fn row_key(policy: &str, r: &EvalRecord) -> RowKey {
    let chamfer = r
        .chamfer_threshold
        .map_or(String::new(), |d| format!("{d}"));
    (
        policy.to_string(),
        r.protocol.clone(),
        r.backend.clone(),
        r.goals.clone(),
        chamfer,
    )
}

/// Reads every `eval_*.json` of every policy folder under `dir`.
fn read_records(dir: &Path) -> anyhow::Result<BTreeMap<RowKey, Row>> {
    let mut rows: BTreeMap<RowKey, Row> = BTreeMap::new();
    let mut folders: Vec<PathBuf> = std::fs::read_dir(dir)
        .with_context(|| format!("reading {}", dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.is_dir())
        .collect();
    folders.sort();
    for folder in folders {
        let policy = folder
            .file_name()
            .map(|n| n.to_string_lossy().to_string())
            .unwrap_or_default();
        let mut files: Vec<PathBuf> = std::fs::read_dir(&folder)?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| {
                p.extension().is_some_and(|x| x == "json")
                    && p.file_name()
                        .is_some_and(|n| n.to_string_lossy().starts_with("eval_"))
            })
            .collect();
        files.sort();
        for file in files {
            let text = std::fs::read_to_string(&file)
                .with_context(|| format!("reading {}", file.display()))?;
            let record: EvalRecord = serde_json::from_str(&text)
                .with_context(|| format!("{}: not an evaluation record", file.display()))?;
            check_against_csv(&folder, &file, &record)?;
            let row = rows.entry(row_key(&policy, &record)).or_default();
            let threshold = record.success_threshold_rad;
            match record.policy.as_str() {
                "random" => row.random.push((threshold, record)),
                _ => row.checkpoint.push((threshold, record)),
            }
        }
    }
    Ok(rows)
}

/// The record's overall success must be the CSV's `overall` row (else the CSV was edited or
/// swapped by hand).
fn check_against_csv(folder: &Path, file: &Path, record: &EvalRecord) -> anyhow::Result<()> {
    let csv_path = folder.join(&record.csv);
    let csv = std::fs::read_to_string(&csv_path).with_context(|| {
        format!(
            "{} names {}, which cannot be read: re-run the command it records",
            file.display(),
            csv_path.display()
        )
    })?;
    let overall = csv
        .lines()
        .find_map(|line| line.strip_prefix("overall,"))
        .with_context(|| format!("{}: no `overall` row", csv_path.display()))?;
    let fields: Vec<&str> = overall.split(',').collect();
    let mean: f64 = fields
        .get(2)
        .and_then(|v| v.parse().ok())
        .with_context(|| format!("{}: unreadable `overall` row", csv_path.display()))?;
    if (mean - record.success_mean).abs() > 5e-6 {
        bail!(
            "{} says success {:.6} but {} says {mean:.6}: the CSV and its record disagree; re-run `{}`",
            file.display(),
            record.success_mean,
            csv_path.display(),
            record.command
        );
    }
    Ok(())
}

fn cell(records: &[(f64, EvalRecord)], threshold: f64) -> Option<String> {
    records
        .iter()
        .find(|(t, _)| (t - threshold).abs() < 1e-9)
        .map(|(_, r)| format!("{:.3} ± {:.3}", r.success_mean, r.success_std))
}

/// The Markdown table of every policy's evaluations.
pub fn render_table(dir: &Path) -> anyhow::Result<String> {
    let rows = read_records(dir)?;
    let mut out = String::from(
        "| policy | task | goals evaluated | backend | seeds × objects × episodes | success θ̄ = 0.1 | success θ̄ = 0.4 | other criterion | random θ̄ = 0.1 / 0.4 | paper, θ̄ = 0.1 |\n|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for ((policy, protocol, backend, goals, chamfer), row) in &rows {
        let Some((_, first)) = row.checkpoint.first() else {
            continue;
        };
        // Criteria other than Δθ ≤ θ̄ alone (the vision criterion, a lift) get their own column.
        let special = !chamfer.is_empty() || goals.starts_with("lift");
        let dash = || "—".to_string();
        let main = |t| cell(&row.checkpoint, t).unwrap_or_else(dash);
        let others: Vec<String> = row
            .checkpoint
            .iter()
            .filter(|(t, _)| (t - 0.1).abs() > 1e-9 && (t - 0.4).abs() > 1e-9 || special)
            .map(|(t, r)| {
                let criterion = match r.chamfer_threshold {
                    _ if r.goals.starts_with("lift") => r.goals.clone(),
                    Some(d) => format!("θ̄ = {t} ∨ d_C ≤ {d}"),
                    None => format!("θ̄ = {t}"),
                };
                format!("{criterion}: {:.3} ± {:.3}", r.success_mean, r.success_std)
            })
            .collect();
        let (s01, s04) = if !special {
            (main(0.1), main(0.4))
        } else {
            (dash(), dash())
        };
        let random =
            |t| cell(&row.random, t).map(|c| c.split(' ').next().unwrap_or("").to_string());
        let random = match (random(0.1), random(0.4)) {
            _ if special => match row.random.first() {
                Some((_, r)) => format!("{:.3}", r.success_mean),
                None => dash(),
            },
            (None, None) => match row.random.first() {
                Some((_, r)) => format!("{:.3}", r.success_mean),
                None => dash(),
            },
            (a, b) => format!("{} / {}", a.unwrap_or_else(dash), b.unwrap_or_else(dash)),
        };
        let goals = goals.replace('|', "\\|");
        out.push_str(&format!(
            "| `{policy}` | `{}` | {goals} (`--protocol {protocol}`) | {backend} | {} × {} × {} | {s01} | {s04} | {} | {random} | {} |\n",
            first.task,
            first.seeds.len(),
            first.objects,
            first.episodes_per_object,
            if others.is_empty() { dash() } else { others.join("; ") },
            if protocol == "paper" || first.task.starts_with("lift") {
                paper_figure(&first.task).unwrap_or("—")
            } else {
                "—"
            },
        ));
    }
    Ok(out)
}

pub fn policies_table(args: PoliciesTableArgs) -> anyhow::Result<()> {
    let table = render_table(&args.dir)?;
    let mut stale = Vec::new();
    for path in &args.files {
        let text =
            std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
        let updated = with_block(&text, TABLE_BEGIN, TABLE_END, &format!("\n{table}"), path)?;
        if updated == text {
            continue;
        }
        if args.check {
            stale.push(path.display().to_string());
        } else {
            inhand_tasks::state_bank::write_atomically(path, updated.as_bytes())?;
            println!("wrote the results table into {}", path.display());
        }
    }
    if !stale.is_empty() {
        bail!(
            "the results table of {} does not match the evaluation records under {}: run `inhand policies-table`",
            stale.join(", "),
            args.dir.display()
        );
    }
    if args.check {
        println!(
            "the results tables match the evaluation records under {}",
            args.dir.display()
        );
    }
    Ok(())
}
