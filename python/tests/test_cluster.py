"""inhand.cluster on a real multi-node Ray cluster on this machine (a head without CPUs and two
worker nodes of one CPU each, `ray.cluster_utils.Cluster`): one worker is `inhand train` bit
for bit, two workers solve the pendulum and train the cube stage into a checkpoint that
`inhand eval` reads; vector and vision DAgger students train as `inhand distill` does; a
worker killed mid-rollout, a NaN batch, a removed node and a driver killed with -9 lose no
update and count none twice; bad calls fail with messages that name the fix. Skipped when Ray is not installed (scripts/test_python.sh installs it)."""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

ray = pytest.importorskip("ray")
from ray.cluster_utils import Cluster  # noqa: E402

import inhand.cluster  # noqa: E402
from conftest import BACKENDS, REPO  # noqa: E402

INHAND = REPO / "target" / "release" / "inhand"
STORE = 80 * 2**20

#: The pendulum recipe of learners/tests/pendulum.rs, through `--set`.
PENDULUM = [
    "--task", "pendulum", "--quiet", "--final-eval-episodes", "0", "--seed", "1",
    "--set", "ppo.gamma=0.98", "--set", "update.minibatches=8", "--set", "update.epochs=10",
    "--set", "network.hidden=[64, 64]", "--set", "ppo.anneal_lr=true", "--set", "ppo.actor_lr=1e-3",
    "--set", "ppo.critic_lr=1e-3", "--set", "ppo.value_coef=0.5", "--set", "ppo.reward_scale=0.1",
    "--set", "network.init_log_std=-0.5", "--set", "update.max_grad_norm=0.5", "--set", "threads=1",
]


@pytest.fixture(scope="module")
def cluster():
    c = Cluster(
        initialize_head=True,
        head_node_args={"num_cpus": 0, "object_store_memory": STORE, "include_dashboard": False},
    )
    for _ in range(2):
        c.add_node(num_cpus=1, object_store_memory=STORE)
    c.wait_for_nodes()
    inhand.cluster.connect(c.address)
    yield c
    ray.shutdown()
    c.shutdown()


def rows(run: Path) -> list[dict[str, str]]:
    with open(run / "metrics.csv", newline="") as f:
        return list(csv.DictReader(f))


def learned(run: Path) -> list[dict[str, str]]:
    """metrics.csv without its clocks."""
    return [{k: v for k, v in r.items() if k not in ("wall_s", "env_steps_per_s")} for r in rows(run)]


def steps_per_update(run: Path) -> list[int]:
    steps = [int(r["env_steps"]) for r in rows(run)]
    return [b - a for a, b in zip([0] + steps, steps)]


def latest(run: Path) -> Path:
    """The checkpoint `checkpoints/latest` names."""
    return run / "checkpoints" / (run / "checkpoints" / "latest").read_text().strip()


def latest_weights(run: Path) -> bytes:
    return (latest(run) / "model.safetensors").read_bytes()


def cluster_json(run: Path) -> dict:
    return json.loads((run / "cluster.json").read_text())


needs_binary = pytest.mark.skipif(not INHAND.is_file(), reason="target/release/inhand not built")


@needs_binary
def test_one_worker_is_inhand_train_bit_for_bit(cluster, tmp_path: Path) -> None:
    args = PENDULUM + ["--total-steps", "4096", "--set", "update.rollout_steps=64", "--set", "checkpoint_every=4"]
    local, remote = tmp_path / "local", tmp_path / "cluster"
    subprocess.run([str(INHAND), "train", *args, "--num-envs", "8", "--out", str(local)],
                   check=True, capture_output=True)
    inhand.cluster.train(args + ["--out", str(remote)], workers=1, envs_per_worker=8)
    assert len(rows(local)) == 8
    assert learned(local) == learned(remote)
    assert latest_weights(local) == latest_weights(remote)
    # The one-worker run's checkpoint keeps the run state: it resumes exactly, here locally.
    assert (latest(remote) / "run_state.json.gz").is_file()


@needs_binary
def test_one_worker_and_inhand_train_resume_each_other_exactly(cluster, tmp_path: Path) -> None:
    # A fixed learning rate: a resumed run's larger --total-steps would change an annealed one.
    args = PENDULUM + ["--set", "update.rollout_steps=64", "--set", "ppo.anneal_lr=false",
                       "--set", "checkpoint_every=4"]
    more = ["--resume", "--total-steps", "6144", "--quiet", "--final-eval-episodes", "0"]
    whole, a, b = tmp_path / "whole", tmp_path / "a", tmp_path / "b"
    subprocess.run([str(INHAND), "train", *args, "--num-envs", "8", "--total-steps", "6144",
                    "--out", str(whole)], check=True, capture_output=True)
    # Cluster first, then locally.
    inhand.cluster.train(args + ["--total-steps", "4096", "--out", str(a)], workers=1, envs_per_worker=8)
    subprocess.run([str(INHAND), "train", "--out", str(a), *more], check=True, capture_output=True)
    # Locally first, then on the cluster.
    subprocess.run([str(INHAND), "train", *args, "--num-envs", "8", "--total-steps", "4096",
                    "--out", str(b)], check=True, capture_output=True)
    inhand.cluster.train(["--out", str(b), *more], workers=1, envs_per_worker=8)
    assert len(rows(whole)) == 12
    assert learned(a) == learned(whole) == learned(b)
    assert latest_weights(a) == latest_weights(whole) == latest_weights(b)


@needs_binary
def test_two_workers_solve_the_pendulum(cluster, tmp_path: Path) -> None:
    run = tmp_path / "solve"
    inhand.cluster.train(
        PENDULUM + ["--total-steps", "300000", "--set", "update.rollout_steps=128", "--out", str(run)],
        workers=2, envs_per_worker=8,
    )
    assert set(steps_per_update(run)) == {2 * 8 * 128}
    stats = cluster_json(run)
    assert (stats["workers"], stats["live_workers"], stats["failed_replies"]) == (2, 2, 0)
    out = subprocess.run([str(INHAND), "eval", str(run), "--episodes-per-object", "16", "--seeds", "0"],
                         check=True, capture_output=True, text=True).stdout
    ret = float(out.split("return ")[1].split()[0])
    assert ret >= -200.0, out


@needs_binary
def test_two_workers_train_the_cube_stage_into_a_checkpoint_eval_reads(cluster, tmp_path: Path) -> None:
    run = tmp_path / "cube"
    inhand.cluster.train(
        ["--task", "up@cube", "--backend", BACKENDS[0], "--out", str(run), "--quiet",
         "--total-steps", "96", "--final-eval-episodes", "0", "--set", "update.rollout_steps=8",
         "--set", "threads=1", "--set", "task.termination.max_episode_steps=6"],
        workers=2, envs_per_worker=2,
    )
    assert [int(r["update"]) for r in rows(run)] == [1, 2, 3]
    assert set(steps_per_update(run)) == {2 * 2 * 8}
    assert (run / "learning_curve.png").is_file()
    out = subprocess.run([str(INHAND), "eval", str(run), "--episodes-per-object", "1", "--seeds", "0",
                          "--num-envs", "1"], check=True, capture_output=True, text=True).stdout
    assert "success" in out, out


@needs_binary
def test_dagger_students_train_on_the_cluster_as_inhand_distill(cluster, tmp_path: Path) -> None:
    teacher = tmp_path / "teacher"
    subprocess.run([str(INHAND), "train", *PENDULUM, "--num-envs", "8", "--total-steps", "4096",
                    "--set", "update.rollout_steps=64", "--out", str(teacher)], check=True, capture_output=True)
    args = ["--teacher", str(teacher), "--task", "pendulum", "--quiet", "--total-steps", "2048",
            "--set", "update.rollout_steps=64", "--set", "threads=1"]
    local, one, two = tmp_path / "local", tmp_path / "one", tmp_path / "two"
    subprocess.run([str(INHAND), "distill", *args, "--num-envs", "8", "--out", str(local)],
                   check=True, capture_output=True)
    inhand.cluster.distill(args + ["--out", str(one)], workers=1, envs_per_worker=8)
    assert len(rows(local)) == 4 and "kl_teacher_student" in rows(local)[0]
    assert learned(local) == learned(one)
    assert latest_weights(local) == latest_weights(one)
    inhand.cluster.distill(args + ["--out", str(two)], workers=2, envs_per_worker=4)
    assert set(steps_per_update(two)) == {2 * 4 * 64}
    out = subprocess.run([str(INHAND), "eval", str(two), "--episodes-per-object", "2", "--seeds", "0"],
                         check=True, capture_output=True, text=True).stdout
    assert "return" in out, out


#: A small vision student (tests/cli_support's SMALL_VISION): 80×60 cameras, 6 mm voxels.
SMALL_VISION = [
    "--set", 'student.space="points"', "--set", "task.points.width_px=80",
    "--set", "task.points.height_px=60", "--set", "task.points.cloud.scene_points=2000",
    "--set", "task.points.cloud.goal_points=500", "--set", "task.points.cloud.voxel_m=0.006",
    "--set", "vision.stem_channels=8", "--set", "vision.stage_channels=[8,16]",
    "--set", "vision.cloud_embedding=32", "--set", "vision.gru_width=32",
    "--set", "vision.vector_hidden=[32]", "--set", "update.rollout_steps=16",
    "--set", "update.epochs=1", "--set", "update.minibatches=1", "--set", "threads=1",
]


@needs_binary
def test_vision_students_train_on_the_cluster_as_inhand_distill(cluster, tmp_path: Path) -> None:
    """The workers render the cameras and send their voxel clouds: one worker is `inhand
    distill` bit for bit, two learn from both and write a checkpoint `inhand eval` reads."""
    args = ["--teacher", str(REPO / "policies" / "up-cube"), "--backend", "rapier", "--quiet",
            "--total-steps", "64", *SMALL_VISION]
    local, one, two = tmp_path / "local", tmp_path / "one", tmp_path / "two"
    subprocess.run([str(INHAND), "distill", *args, "--num-envs", "2", "--out", str(local)],
                   check=True, capture_output=True)
    inhand.cluster.distill(args + ["--out", str(one)], workers=1, envs_per_worker=2)
    assert len(rows(local)) == 2 and "kl_teacher_student" in rows(local)[0]
    kl = [[r["update"], r["kl_teacher_student"]] for r in rows(local)]
    assert kl == [[r["update"], r["kl_teacher_student"]] for r in rows(one)]
    assert latest_weights(local) == latest_weights(one)
    inhand.cluster.distill(args + ["--out", str(two)], workers=2, envs_per_worker=1)
    assert set(steps_per_update(two)) == {2 * 16}
    assert cluster_json(two)["refused_batches"] == 0
    out = subprocess.run([str(INHAND), "eval", str(two), "--backend", "rapier",
                          "--episodes-per-object", "1", "--seeds", "0"],
                         check=True, capture_output=True, text=True).stdout
    assert "success" in out, out


def test_a_killed_worker_and_a_nan_batch_lose_no_update(cluster, tmp_path: Path) -> None:
    run = tmp_path / "faults"
    driver = inhand.cluster.train(
        PENDULUM + ["--total-steps", str(10 * 128), "--set", "update.rollout_steps=16", "--out", str(run)],
        workers=2, envs_per_worker=4,
        faults=[{"round": 3, "worker": 1, "kind": "exit"}, {"round": 6, "worker": 0, "kind": "nan"}],
    )
    # Updates 3 and 6 learned from one worker's 4 × 16 rows, every other from both; the run
    # takes one more update to reach its 1280 steps.
    assert steps_per_update(run) == [128, 128, 64, 128, 128, 64, 128, 128, 128, 128, 128]
    assert [int(r["update"]) for r in rows(run)] == list(range(1, len(rows(run)) + 1))
    stats = cluster_json(run)
    assert (stats["failed_replies"], stats["refused_batches"], stats["live_workers"]) == (1, 1, 2)
    assert any("worker 1 replaced" in e for e in driver.events), driver.events


def test_a_removed_node_leaves_the_run_on_the_others(cluster, tmp_path: Path) -> None:
    run = tmp_path / "node"

    def remove_worker_1_node(round_index: int, driver: inhand.cluster.RayDriver) -> None:
        if round_index == 3:
            node_id = driver.slots[1].node
            (node,) = [n for n in cluster.list_all_nodes() if n.node_id == node_id]
            cluster.remove_node(node)

    try:
        driver = inhand.cluster.train(
            PENDULUM + ["--total-steps", str(8 * 128), "--set", "update.rollout_steps=16", "--out", str(run)],
            workers=2, envs_per_worker=4, on_round=remove_worker_1_node, replace_timeout_s=5.0,
        )
    finally:
        cluster.add_node(num_cpus=1, object_store_memory=STORE)
        cluster.wait_for_nodes()
    per_update = steps_per_update(run)
    assert per_update[:2] == [128, 128] and set(per_update[2:]) == {64}, per_update
    assert cluster_json(run)["live_workers"] == 1
    assert driver.live_workers() == 0  # shut down at the end
    assert any("goes on with 1 workers" in e for e in driver.events), driver.events


def test_a_driver_killed_with_9_resumes_with_nothing_lost(cluster, tmp_path: Path) -> None:
    run = tmp_path / "kill9"
    base = [sys.executable, "-m", "inhand.train", "--ray-address", cluster.address,
            "--workers", "2", "--envs-per-worker", "2", "--out", str(run)]
    args = PENDULUM + ["--set", "update.rollout_steps=16", "--set", "checkpoint_every=2"]
    driver = subprocess.Popen(base + args + ["--total-steps", str(10**7)],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 180
    while time.time() < deadline:
        if (run / "checkpoints" / "latest").exists() and (run / "metrics.csv").exists() and len(rows(run)) >= 5:
            break
        time.sleep(0.2)
    os.kill(driver.pid, signal.SIGKILL)
    driver.wait()
    ckpt = json.loads((latest(run) / "config.json").read_text())
    done = ckpt["counters"]
    target = done["env_steps"] + 4 * 64
    subprocess.run(base + ["--resume", "--total-steps", str(target)] + PENDULUM[:5],
                   check=True, capture_output=True, timeout=300)
    updates = [int(r["update"]) for r in rows(run)]
    assert updates == list(range(1, done["updates"] + 5)), updates
    assert int(rows(run)[-1]["env_steps"]) == target


def test_bad_calls_name_the_fix(cluster, tmp_path: Path) -> None:
    with pytest.raises(RuntimeError, match="need 3 CPUs; the Ray cluster has 2"):
        inhand.cluster.train(PENDULUM + ["--out", str(tmp_path / "many")], workers=3, envs_per_worker=1)
    with pytest.raises(ValueError, match="must be at least 1"):
        inhand.cluster.train(PENDULUM, workers=0, envs_per_worker=1)
    gone = subprocess.run(
        [sys.executable, "-m", "inhand.train", "--ray-address", "127.0.0.1:1", "--workers", "1",
         "--envs-per-worker", "1", "--task", "pendulum", "--out", str(tmp_path / "gone")],
        capture_output=True, text=True, timeout=60,
    )
    assert gone.returncode == 2 and "no Ray cluster answers at 127.0.0.1:1" in gone.stderr, gone.stderr
    with pytest.raises(RuntimeError, match="--num-envs 3 is not --workers"):
        inhand.cluster.train(PENDULUM + ["--num-envs", "3", "--out", str(tmp_path / "n")],
                             workers=2, envs_per_worker=2)
