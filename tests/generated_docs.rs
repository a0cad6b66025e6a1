//! Generated documentation stays true: the results tables of `policies/README.md` and
//! `README.md` are what the evaluation records in the policy folders give (`inhand
//! policies-table --check`), and docs/tasks.md's key table is what `TaskConfig` gives (`inhand
//! task-keys --check`); a folder whose CSV disagrees with its record, or a file without the
//! table's markers, is an error that names the file.

mod cli_support;

use cli_support::{fails, ok, scratch};
use std::path::Path;

fn repo() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

#[test]
fn the_shipped_tables_match_the_evaluation_records() {
    let root = repo();
    let out = ok(root, &["policies-table", "--check"]);
    assert!(out.contains("match"), "{out}");
}

/// A copy of one shipped policy folder's records (no weights needed) under `dir/policies`.
fn copy_records(dir: &Path, policy: &str) -> std::path::PathBuf {
    let from = repo().join("policies").join(policy);
    let to = dir.join("policies").join(policy);
    std::fs::create_dir_all(&to).unwrap();
    for entry in std::fs::read_dir(&from).unwrap() {
        let path = entry.unwrap().path();
        let name = path.file_name().unwrap().to_string_lossy().to_string();
        if name.starts_with("eval_") {
            std::fs::copy(&path, to.join(&name)).unwrap();
        }
    }
    to
}

#[test]
fn a_table_is_written_from_the_records_and_checked() {
    let dir = scratch("policies-table");
    copy_records(&dir, "up-cube");
    std::fs::write(
        dir.join("TABLE.md"),
        "# t\n<!-- results-table:begin -->\nstale\n<!-- results-table:end -->\ntail\n",
    )
    .unwrap();
    let file = ["--dir", "policies", "--file", "TABLE.md"];
    let err = fails(&dir, &[&["policies-table", "--check"][..], &file].concat());
    assert!(
        err.contains("TABLE.md") && err.contains("policies-table"),
        "{err}"
    );
    ok(&dir, &[&["policies-table"][..], &file].concat());
    let text = std::fs::read_to_string(dir.join("TABLE.md")).unwrap();
    assert!(
        text.contains("| `up-cube` |") && text.ends_with("tail\n"),
        "{text}"
    );
    ok(&dir, &[&["policies-table", "--check"][..], &file].concat());
}

#[test]
fn a_csv_that_disagrees_with_its_record_is_refused() {
    let dir = scratch("policies-table-tampered");
    let folder = copy_records(&dir, "up-cube");
    let csv = std::fs::read_dir(&folder)
        .unwrap()
        .map(|e| e.unwrap().path())
        .find(|p| p.extension().is_some_and(|x| x == "csv"))
        .expect("a CSV in policies/up-cube");
    let text = std::fs::read_to_string(&csv).unwrap();
    let tampered: String = text
        .lines()
        .map(|line| match line.strip_prefix("overall,") {
            Some(rest) => {
                let mut fields: Vec<&str> = rest.split(',').collect();
                fields[2] = "0.999999";
                format!("overall,{}\n", fields.join(","))
            }
            None => format!("{line}\n"),
        })
        .collect();
    std::fs::write(&csv, tampered).unwrap();
    std::fs::write(
        dir.join("TABLE.md"),
        "<!-- results-table:begin -->\n<!-- results-table:end -->\n",
    )
    .unwrap();
    let err = fails(
        &dir,
        &["policies-table", "--dir", "policies", "--file", "TABLE.md"],
    );
    assert!(err.contains("disagree") && err.contains(".csv"), "{err}");
}

#[test]
fn a_file_without_the_markers_is_named() {
    let dir = scratch("policies-table-markers");
    copy_records(&dir, "up-cube");
    std::fs::write(dir.join("TABLE.md"), "no table here\n").unwrap();
    let err = fails(
        &dir,
        &["policies-table", "--dir", "policies", "--file", "TABLE.md"],
    );
    assert!(
        err.contains("TABLE.md") && err.contains("results-table"),
        "{err}"
    );
}

/// docs/tasks.md's `[task]` key table is what `TaskConfig` gives (`inhand task-keys --check`),
/// and a page that lacks a key's row is told which.
#[test]
fn the_task_keys_page_matches_the_task_configurations() {
    let out = ok(repo(), &["task-keys", "--check"]);
    assert!(out.contains("matches"), "{out}");
    let dir = scratch("task-keys");
    let page = std::fs::read_to_string(repo().join("docs/tasks.md")).unwrap();
    let without: String = page
        .lines()
        .filter(|l| !l.starts_with("| `goals.settle_steps`"))
        .map(|l| format!("{l}\n"))
        .collect();
    std::fs::write(dir.join("tasks.md"), without).unwrap();
    let err = fails(&dir, &["task-keys", "--file", "tasks.md"]);
    assert!(err.contains("goals.settle_steps"), "{err}");
}
