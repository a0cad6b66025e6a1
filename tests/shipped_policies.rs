//! The shipped policies keep loading and acting the same across refactors:
//! - every `policies/*/config.json` reads (the flat learner settings of before their nesting
//!   through `config::migrate_flat_keys`) and its settings validate;
//! - two of them, a teacher and a GRU student, evaluate to the numbers recorded in
//!   `tests/fixtures/shipped_eval/` by the binary of main before the nesting (83667ae): the same
//!   per-seed success, episode lengths and returns.

mod cli_support;

use std::path::{Path, PathBuf};

use inhand_learners::checkpoint::read_meta;
use inhand_learners::config::migrate_flat_keys;

fn repo() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn shipped() -> Vec<PathBuf> {
    let mut dirs: Vec<PathBuf> = std::fs::read_dir(repo().join("policies"))
        .expect("policies/")
        .map(|e| e.expect("entry").path())
        .filter(|p| p.join("config.json").is_file())
        .collect();
    dirs.sort();
    dirs
}

#[test]
fn every_shipped_config_loads_through_the_migration() {
    let dirs = shipped();
    assert!(dirs.len() >= 7, "{dirs:?}");
    let mut flat = 0;
    for dir in dirs {
        let meta = read_meta(&dir).unwrap_or_else(|e| panic!("{}: {e}", dir.display()));
        meta.config
            .validate()
            .unwrap_or_else(|e| panic!("{}: {e}", dir.display()));
        // A policy shipped before the nesting is flat on disk, and moving its keys is what
        // gives the settings read above; a later one reads as it is.
        let text = std::fs::read_to_string(dir.join("config.json")).unwrap();
        let mut raw: serde_json::Value = serde_json::from_str(&text).unwrap();
        let moved = migrate_flat_keys(&mut raw["config"]).unwrap();
        flat += usize::from(!moved.is_empty());
        let migrated: inhand_learners::Config = serde_json::from_value(raw["config"].clone())
            .unwrap_or_else(|e| panic!("{}: {e}", dir.display()));
        assert_eq!(migrated, meta.config, "{}", dir.display());
    }
    assert!(
        flat >= 7,
        "the flat layout must stay exercised: {flat} flat configs"
    );
}

#[cfg(feature = "mujoco")]
#[test]
fn two_shipped_policies_evaluate_to_their_recorded_numbers() {
    let fixtures = repo().join("tests/fixtures/shipped_eval");
    for policy in ["up-cube", "up-cube-gru-student"] {
        let out = cli_support::scratch(&format!("shipped-{policy}"));
        let out_dir = out.display().to_string();
        let text = cli_support::ok(
            repo(),
            &[
                "eval",
                &format!("policies/{policy}"),
                "--backend",
                "mujoco",
                "--protocol",
                "train",
                "--episodes-per-object",
                "4",
                "--seeds",
                "0",
                "--num-envs",
                "4",
                "--success-threshold-rad",
                "0.1,0.4",
                "--out",
                &out_dir,
            ],
        );
        let summary: String = text
            .lines()
            .filter(|l| l.starts_with("policies/"))
            .map(|l| format!("{l}\n"))
            .collect();
        let recorded = std::fs::read_to_string(fixtures.join(format!("{policy}.summary")))
            .expect("recorded summary");
        assert_eq!(summary, recorded, "{policy}");
        for theta in ["0.1", "0.4"] {
            let csv = std::fs::read_to_string(out.join(format!("eval_theta_{theta}.csv")))
                .expect("the evaluation's CSV");
            let recorded =
                std::fs::read_to_string(fixtures.join(format!("{policy}.theta_{theta}.csv")))
                    .expect("recorded CSV");
            assert_eq!(csv, recorded, "{policy} at θ̄ = {theta}");
        }
    }
}
