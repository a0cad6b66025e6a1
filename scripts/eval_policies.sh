#!/usr/bin/env bash
# Re-evaluates every shipped policy (policies/*/) and writes its eval CSVs and records
# (eval_<label>_theta_<θ̄>.csv / .json, by `inhand eval --label`), random actions beside each on
# the same goals; then regenerates the results tables (`inhand policies-table`). The exact
# commands of the figures in policies/README.md and README.md. MuJoCo, as the policies were
# trained; about 40 minutes on 2 cores (the vision student renders both cameras every step).
# Needs the `mujoco` feature: ./scripts/setup.sh first.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
cargo build --release --workspace --features inhand/mujoco
inhand=./target/release/inhand
both() { # policy, label, eval flags…: the policy, then random actions on its goals
  local policy="$1" label="$2"; shift 2
  "$inhand" eval "policies/$policy" --backend mujoco --label "$label" "$@"
  "$inhand" eval --random-policy --like "policies/$policy" --backend mujoco \
    --out "policies/$policy" --label "$label-random" "$@"
}
cube=(--episodes-per-object 50 --seeds 0,1,2 --success-threshold-rad 0.1,0.4)
both up-cube train-mujoco "${cube[@]}"
both up-cube paper-mujoco --protocol paper "${cube[@]}"
both up-cube-student train-mujoco "${cube[@]}"
both up-cube-gru train-mujoco "${cube[@]}"
both up-cube-gru-student train-mujoco "${cube[@]}"
both up-egad paper-mujoco --protocol paper --episodes-per-object 100 --seeds 0,1,2 \
  --success-threshold-rad 0.1,0.4
both up-cube-so3 paper-mujoco --protocol paper --episodes-per-object 100 --seeds 0,1,2 \
  --success-threshold-rad 0.1,0.4 --num-envs 50
both lift-cube train-mujoco --episodes-per-object 20 --seeds 0,1,2
# The palm-down tasks: the table on uniform and on yaw goals; the in-air task at full gravity,
# reset from the lifting policy's harvested end states (the bank its config names).
paper=(--protocol paper --episodes-per-object 100 --seeds 0,1,2 --success-threshold-rad 0.1,0.4 --num-envs 50)
both down-table-cube paper-mujoco "${paper[@]}"
both down-table-cube yaw-mujoco "${paper[@]}" --set 'task.goals.distribution="palm_normal"'
"$inhand" bank harvest --policy policies/lift-cube --backend mujoco --states 250 --out runs/banks/lift-cube.bank
both down-air-cube paper-mujoco "${paper[@]}" --set task.gravity_curriculum=null --set task.gravity_z_m_s2=-9.81
# The vision student: the paper's vision criterion (θ̄ = 0.2 or Chamfer ≤ 0.01), and plain Δθ.
both up-cube-vision vision-criterion-mujoco --episodes-per-object 50 --seeds 0,1,2 --num-envs 8 \
  --success-threshold-rad 0.2 --set task.termination.chamfer.threshold=0.01
both up-cube-vision train-mujoco --episodes-per-object 20 --seeds 0,1,2 --num-envs 8 \
  --success-threshold-rad 0.1,0.4
"$inhand" policies-table
