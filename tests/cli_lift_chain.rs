//! The paper's chain for the palm-down in-air task through the real binary: a lifting policy is
//! trained, `bank harvest` keeps the end states of its successful lifts, and `down-air` trains
//! from that bank. The lift threshold is opened wide so that a policy trained for seconds lifts.

mod cli_support;

use cli_support::{fails, ok, scratch};

#[test]
fn lift_then_harvest_then_down_air() {
    let dir = scratch("lift-chain");
    ok(
        &dir,
        &[
            "train",
            "--task",
            "lift@cube",
            "--num-envs",
            "2",
            "--total-steps",
            "32",
            "--set",
            "task.lift_reward.threshold_m=1.0",
            "--set",
            "task.termination.lift_hold_steps=3",
            "--out",
            "lift",
            "--quiet",
            "--final-eval-episodes=0",
        ],
    );
    let text = ok(
        &dir,
        &[
            "bank",
            "harvest",
            "--policy",
            "lift",
            "--states",
            "3",
            "--num-envs",
            "2",
            "--out",
            "bank.json",
        ],
    );
    assert!(text.contains("wrote 3 states to bank.json"), "{text}");
    let bank: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("bank.json")).unwrap()).unwrap();
    let state = &bank["objects"]["cube"][0];
    assert_eq!(state["actuator_targets_rad"].as_array().unwrap().len(), 20);
    ok(
        &dir,
        &[
            "train",
            "--task",
            "down-air@cube",
            "--num-envs",
            "2",
            "--total-steps",
            "32",
            "--set",
            "task.state_bank.path=\"bank.json\"",
            "--out",
            "air",
            "--quiet",
            "--final-eval-episodes=0",
        ],
    );
    // Only lifting policies are harvested.
    let err = fails(
        &dir,
        &["bank", "harvest", "--policy", "air", "--out", "x.json"],
    );
    assert!(err.contains("needs a `lift` policy"), "{err}");
}
