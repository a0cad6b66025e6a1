//! `inhand task-keys`: the table of every `[task]` key in `docs/tasks.md`, its *paper* and
//! *default* columns generated from `TaskConfig::new` and `TaskConfig::recommended` of every
//! task kind, so the page cannot drift from the code. The *unit* and *meaning* cells are kept
//! from the page, by key; a key the code has and the page lacks (or the reverse) is an error
//! naming it. `--check` fails when the page is not what the code gives (a test runs it).

use std::collections::BTreeMap;
use std::path::PathBuf;

use anyhow::{bail, Context};
use clap::Args;
use inhand_tasks::{TaskConfig, TaskKind};
use serde_json::Value;

use super::marked_block::block_range;

/// Marks the start of the generated table in the page.
pub const KEYS_BEGIN: &str = "<!-- task-keys:begin -->";
/// Marks its end.
pub const KEYS_END: &str = "<!-- task-keys:end -->";
const HEADER: &str = "| key | unit | paper | default | meaning |\n|---|---|---|---|---|\n";

#[derive(Args, Clone, Debug)]
pub struct TaskKeysArgs {
    /// The page holding the table between the task-keys markers.
    #[arg(long, default_value = "docs/tasks.md")]
    pub file: PathBuf,
    /// Only compare: fail if the page's table is not what the code gives.
    #[arg(long)]
    pub check: bool,
}

/// Every settable key (dotted, as `--set task.KEY` takes it) with whether it is an optional
/// section (`null` when off) rather than a value.
fn keys(schema: &Value, prefix: &str, out: &mut Vec<(String, bool)>) {
    let Value::Object(map) = schema else { return };
    for (name, value) in map {
        let key = if prefix.is_empty() {
            name.clone()
        } else {
            format!("{prefix}.{name}")
        };
        if key == "kind" {
            continue;
        }
        match value {
            Value::Object(_) => {
                let optional = TaskKind::ALL.iter().any(|(kind, _)| {
                    lookup(&config_json(TaskConfig::new(*kind)), &key).is_none_or(Value::is_null)
                        || lookup(&config_json(TaskConfig::recommended(*kind)), &key)
                            .is_none_or(Value::is_null)
                });
                if optional {
                    out.push((key.clone(), true));
                }
                keys(value, &key, out);
            }
            _ => out.push((key, false)),
        }
    }
}

fn config_json(config: TaskConfig) -> Value {
    serde_json::to_value(config).unwrap_or(Value::Null)
}

fn lookup<'a>(value: &'a Value, key: &str) -> Option<&'a Value> {
    key.split('.').try_fold(value, |v, part| v.get(part))
}

/// A value as the page shows it: numbers that are simple fractions of π as such.
fn show(value: &Value) -> String {
    if let Some(x) = value.as_f64().filter(|_| value.is_f64()) {
        for (denominator, label) in [(1.0, "π"), (2.0, "π/2"), (4.0, "π/4")] {
            if x > 0.0 && (x - std::f64::consts::PI / denominator).abs() < 1e-9 {
                return label.to_string();
            }
        }
        return format!("{}", (x * 1e6).round() / 1e6);
    }
    match value {
        Value::String(s) => format!("`\"{s}\"`"),
        other => other.to_string(),
    }
}

/// A key's value in one kind's configuration: a section is `on` or `null`; a key inside a
/// section that is off shows the value it takes when the section is turned on.
fn cell_for(config: &Value, schema: &Value, key: &str, section: bool) -> String {
    let own = lookup(config, key);
    if section {
        return match own {
            Some(Value::Null) | None => "null".to_string(),
            Some(_) => "on".to_string(),
        };
    }
    match own {
        Some(v) => show(v),
        None => lookup(schema, key).map_or("—".to_string(), show),
    }
}

/// One column over every task kind: one value, or the kinds that take each value.
fn column(make: fn(TaskKind) -> TaskConfig, key: &str, section: bool) -> String {
    let mut groups: Vec<(String, Vec<&str>)> = Vec::new();
    for (kind, name) in TaskKind::ALL {
        let schema = TaskConfig::schema(kind);
        let value = cell_for(&config_json(make(kind)), &schema, key, section);
        match groups.iter_mut().find(|(v, _)| *v == value) {
            Some((_, kinds)) => kinds.push(name),
            None => groups.push((value, vec![name])),
        }
    }
    if let [(value, _)] = groups.as_slice() {
        return value.clone();
    }
    groups
        .iter()
        .map(|(value, kinds)| {
            let kinds: Vec<String> = kinds.iter().map(|k| format!("`{k}`")).collect();
            format!("{value} ({})", kinds.join(", "))
        })
        .collect::<Vec<_>>()
        .join("; ")
}

/// The unit and meaning cells of the page's current table, by key.
fn hand_written(table: &str) -> BTreeMap<String, (String, String)> {
    let mut cells = BTreeMap::new();
    for line in table.lines().filter(|l| l.starts_with("| `")) {
        // Cells are split on unescaped pipes (`\|` stays inside a cell).
        let mut parts = Vec::new();
        let mut current = String::new();
        let mut chars = line.chars().peekable();
        while let Some(c) = chars.next() {
            if c == '\\' && chars.peek() == Some(&'|') {
                current.push_str("\\|");
                chars.next();
            } else if c == '|' {
                parts.push(std::mem::take(&mut current));
            } else {
                current.push(c);
            }
        }
        // parts: "", key, unit, paper, default, meaning
        if parts.len() >= 6 {
            let key = parts[1].trim().trim_matches('`').to_string();
            cells.insert(
                key,
                (parts[2].trim().to_string(), parts[5].trim().to_string()),
            );
        }
    }
    cells
}

/// The table for the page, keeping its hand-written cells; errors name keys missing either way.
pub fn render(current_table: &str) -> anyhow::Result<String> {
    let mut all = Vec::new();
    keys(&TaskConfig::schema(TaskKind::Up), "", &mut all);
    let written = hand_written(current_table);
    let missing: Vec<&str> = all
        .iter()
        .map(|(k, _)| k.as_str())
        .filter(|k| !written.contains_key(*k))
        .collect();
    let stale: Vec<&String> = written
        .keys()
        .filter(|k| !all.iter().any(|(key, _)| key == *k))
        .collect();
    if !missing.is_empty() || !stale.is_empty() {
        bail!(
            "docs/tasks.md's task-keys table is out of step with TaskConfig: keys without a row (add a row with their unit and meaning): {missing:?}; rows of keys the code no longer has (remove them): {stale:?}"
        );
    }
    let mut out = String::from(HEADER);
    for (key, section) in &all {
        let (unit, meaning) = &written[key];
        out.push_str(&format!(
            "| `{key}` | {unit} | {} | {} | {meaning} |\n",
            column(TaskConfig::new, key, *section),
            column(TaskConfig::recommended, key, *section),
        ));
    }
    Ok(out)
}

pub fn task_keys(args: TaskKeysArgs) -> anyhow::Result<()> {
    let text = std::fs::read_to_string(&args.file)
        .with_context(|| format!("reading {}", args.file.display()))?;
    let range = block_range(&text, KEYS_BEGIN, KEYS_END, &args.file)?;
    let block = &text[range.clone()];
    let Some(table_start) = block.find(HEADER.lines().next().unwrap_or("| key")) else {
        bail!(
            "{}: no `| key | unit | paper | default | meaning |` table between the markers",
            args.file.display()
        );
    };
    let intro = &block[..table_start];
    let table = render(&block[table_start..]).with_context(|| args.file.display().to_string())?;
    let updated = format!(
        "{}{intro}{table}{}",
        &text[..range.start],
        &text[range.end..]
    );
    if updated == text {
        println!(
            "{}: the task-keys table matches the code",
            args.file.display()
        );
        return Ok(());
    }
    if args.check {
        bail!(
            "{}: the task-keys table does not match TaskConfig: run `inhand task-keys`",
            args.file.display()
        );
    }
    inhand_tasks::state_bank::write_atomically(&args.file, updated.as_bytes())?;
    println!("wrote the task-keys table into {}", args.file.display());
    Ok(())
}
