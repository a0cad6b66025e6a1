//! The quick CI run of `inhand-fuzz`: a fixed seed and a bounded number of inputs per reader
//! (a few seconds in all, release build) must find no panic and lose no data, and inputs that
//! once broke a reader must now give a typed error or load.
//!
//! Longer runs: `cargo run --release -p inhand-fuzz -- --target all --seconds 120 --seed S
//! --save-crashes DIR`, then
//! `cargo run --release -p inhand-fuzz -- --target T --replay DIR/FILE` on anything it saved.

use inhand_fuzz::{fuzz_target, replay, seeds, Budget, FuzzOptions, Outcome, Target};

fn scratch(name: &str) -> std::path::PathBuf {
    std::env::temp_dir().join(format!("inhand-fuzz-test-{name}-{}", std::process::id()))
}

/// Inputs per target: under a second each in a release build on one core.
fn inputs(target: Target) -> u64 {
    match target {
        Target::Urdf => 2_000,
        Target::Mjcf => 1_500,
        Target::Mesh => 50_000,
        Target::Config => 20_000,
        Target::Checkpoint => 300,
        Target::Bank => 2_000,
        Target::Cache => 800,
    }
}

#[test]
fn fixed_seed_finds_no_panic_and_loses_no_data() {
    let dir = scratch("run");
    let mut failures = Vec::new();
    for target in Target::ALL {
        let options = FuzzOptions {
            seed: 20_251_215,
            budget: Budget::Inputs(inputs(target)),
            save_crashes: None,
            scratch: dir.clone(),
        };
        let report = fuzz_target(target, &options).unwrap();
        let c = &report.counters;
        println!(
            "{target}: {} inputs, {} ok, {} errors, {} lost, {} panics, {:.2} s",
            c.inputs, c.ok, c.errors, c.lost, c.panics, report.wall_s
        );
        assert_eq!(c.inputs, inputs(target));
        // The seeds are valid files: some inputs must load, or the harness tests nothing.
        assert!(c.ok > 0, "{target}: nothing loaded");
        if c.panics > 0 || c.lost > 0 {
            failures.push(format!("{target}: {:?}", report.findings));
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
    assert!(failures.is_empty(), "{failures:#?}");
}

#[test]
fn every_seed_loads() {
    let dir = scratch("seeds");
    for target in Target::ALL {
        for (i, seed) in seeds(target, &dir.join(target.name()))
            .unwrap()
            .iter()
            .enumerate()
        {
            let outcome = replay(target, seed, &dir.join(target.name())).unwrap();
            assert_eq!(outcome, Outcome::Ok, "{target} seed {i}");
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_same_seed_gives_the_same_counters() {
    let dir = scratch("determinism");
    let run = || {
        fuzz_target(
            Target::Mesh,
            &FuzzOptions {
                seed: 5,
                budget: Budget::Inputs(3000),
                save_crashes: None,
                scratch: dir.clone(),
            },
        )
        .unwrap()
        .counters
    };
    let (mut a, mut b) = (run(), run());
    a.slowest_s = 0.0;
    b.slowest_s = 0.0;
    assert_eq!(a, b);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn inputs_that_once_broke_a_reader_are_errors_now() {
    let dir = scratch("regressions");
    // URDF: 100 000 nested elements overflowed the XML reader's stack (a process abort).
    let depth = 100_000;
    let deep = format!(
        r#"<robot name="r">{}{}<link name="x"/></robot>"#,
        "<a>".repeat(depth),
        "</a>".repeat(depth)
    );
    // URDF: a NaN or zero mesh scale reached the mesh loader (and V-HACD).
    let nan_scale = r#"<robot name="r"><link name="a"><collision><geometry>
        <mesh filename="m.obj" scale="nan 1 0"/></geometry></collision></link></robot>"#;
    for (target, input) in [
        (Target::Urdf, deep.into_bytes()),
        (Target::Urdf, nan_scale.as_bytes().to_vec()),
    ] {
        match replay(target, &input, &dir).unwrap() {
            Outcome::Error(_) => {}
            other => panic!("{target}: {other:?}"),
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}
