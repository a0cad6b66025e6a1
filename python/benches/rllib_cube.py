"""RLlib's own PPO (new API stack, PyTorch) on the cube stage, for comparison with `inhand train`
at equal env steps (docs/experiments/cluster.md). Opt-in: it needs the venv of
``scripts/test_rllib.sh`` (torch and ray[rllib]) and the extension module that
``scripts/test_python.sh`` built.

    PYTHONPATH=python target/pyenv-rllib/bin/python python/benches/rllib_cube.py \
        --backend mujoco --env-steps 400000 --seed 1 --out /tmp/rllib-cube-1.json
    # an `inhand train` run of the same steps and observation, evaluated by the same code:
    PYTHONPATH=python target/pyenv-rllib/bin/python python/benches/rllib_cube.py \
        --backend mujoco --inhand-run /tmp/cl/cl1 --out /tmp/inhand-cube-1.json

The environment is the main job's: ``up@cube`` with the default preset on the ``full``
observation (the goal curriculum runs inside each single-instance environment RLlib
vectorizes, as RLlib has no hook for a trainer-driven one). Train the inhand run with ``--set
observation_space='"full"'`` for the same inputs (its default preset reads ``full_goal_error``). The PPO settings are inhand's default recipe where RLlib has them: 256
environments × 16 steps per update, 4 epochs of 1 024-sample minibatches, clip 0.2, γ 0.99,
λ 0.95, learning rate 3e-4, hidden layers [512, 256, 256], ELU. Afterwards the mean action is
evaluated as ``inhand eval --protocol reached --set task.goals.max_angle_rad=2.0`` evaluates
inhand's runs: goals about the palm normal within 2.0 rad, episodes end on success, θ̄ = 0.1 and
0.4, 3 seeds × 50 episodes. ``--inhand-run RUN`` evaluates an `inhand train` run's latest
checkpoint (``inhand.Policy``) with the same code instead of training, ``--random-actions``
uniform random actions.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
import ray
import torch
from ray.rllib.algorithms.ppo import PPOConfig
from ray.rllib.core.columns import Columns
from ray.rllib.core.rl_module.default_model_config import DefaultModelConfig

import inhand
import inhand.rllib

#: The evaluation goals of docs/experiments/cluster.md's cube-stage table.
EVAL_GOALS = {
    "goal_curriculum": None,
    "goals.distribution": "palm_normal",
    "goals.max_angle_rad": 2.0,
    "goals.resample_on_success": False,
}


def train(args: argparse.Namespace) -> tuple[object, dict]:
    name = inhand.rllib.register_env("up", objects="cube")
    config = (
        PPOConfig()
        .environment(name, env_config={"backend": args.backend, "seed": args.seed})
        .env_runners(num_env_runners=0, num_envs_per_env_runner=args.envs,
                     rollout_fragment_length=16)
        .training(train_batch_size_per_learner=args.envs * 16,
                  minibatch_size=min(1024, args.envs * 4),
                  num_epochs=4, lr=3e-4, gamma=0.99, lambda_=0.95, clip_param=0.2,
                  vf_loss_coeff=1.0, entropy_coeff=0.0, grad_clip=1.0)
        .rl_module(model_config=DefaultModelConfig(fcnet_hiddens=[512, 256, 256],
                                                   fcnet_activation="elu"))
        .debugging(seed=args.seed)
    )
    algo = config.build_algo()
    start, sampled, iterations = time.perf_counter(), 0, 0
    while sampled < args.env_steps:
        result = algo.train()
        sampled = int(result["env_runners"]["num_env_steps_sampled_lifetime"])
        iterations += 1
    wall_s = time.perf_counter() - start
    return algo, {"env_steps": sampled, "iterations": iterations, "train_wall_s": wall_s,
                  "env_steps_per_s": sampled / wall_s}


def rllib_mean_action(algo):
    """The mean action of RLlib's module (the first half of its Gaussian's inputs)."""
    module = algo.get_module()

    def act(obs: np.ndarray, low: np.ndarray, high: np.ndarray) -> np.ndarray:
        with torch.no_grad():
            out = module.forward_inference({Columns.OBS: torch.from_numpy(obs.astype(np.float32))})
        logits = out[Columns.ACTION_DIST_INPUTS].numpy()
        return np.clip(logits[:, : logits.shape[1] // 2], low, high)

    return act


def inhand_space(run: str) -> str:
    """The observation space an `inhand train` run's latest checkpoint reads."""
    run_dir = Path(run)
    latest = run_dir / "checkpoints" / "latest"
    ckpt = run_dir / "checkpoints" / latest.read_text().strip() if latest.is_file() else run_dir
    return json.loads((ckpt / "config.json").read_text())["space_name"]


def inhand_mean_action(run: str):
    """The mean action of an `inhand train` run's latest checkpoint, as `inhand eval` acts."""
    policy = inhand.Policy.load(run)

    def act(obs: np.ndarray, low: np.ndarray, high: np.ndarray) -> np.ndarray:
        return policy.act(obs.astype(np.float32), low=list(low), high=list(high))

    return act


def evaluate(act, args: argparse.Namespace, threshold_rad: float, seed: int, space: str) -> float:
    """Success of the mean action over ``args.episodes`` episodes (an MLP: no episode state)."""
    env = inhand.make_vec("up@cube", backend=args.backend, num_envs=args.episodes, seed=seed,
                          config={**EVAL_GOALS, "termination.success_threshold_rad": threshold_rad},
                          observation_space=space, num_threads=2)
    obs, _ = env.reset(seed=seed)
    low, high = env.single_action_space.low, env.single_action_space.high
    done = np.zeros(args.episodes, bool)
    success = np.zeros(args.episodes, bool)
    while not done.all():
        obs, _, terminated, truncated, info = env.step(act(obs, low, high))
        ended = (terminated | truncated) & ~done
        if ended.any():
            final = info["final_info"]["episode"]["success"]
            success[ended] = final[ended]
            done |= ended
    env.close()
    return float(success.mean())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--backend", default="mujoco")
    parser.add_argument("--env-steps", type=int, default=400_000)
    parser.add_argument("--envs", type=int, default=256)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--episodes", type=int, default=50)
    parser.add_argument("--inhand-run", help="evaluate this `inhand train` run instead")
    parser.add_argument("--random-actions", action="store_true",
                        help="evaluate uniform random actions instead (the floor)")
    parser.add_argument("--out", required=True)
    args = parser.parse_args()
    torch.set_num_threads(2)
    algo = None
    space = "full"  # what inhand.rllib's environments give RLlib
    if args.inhand_run:
        act, record = inhand_mean_action(args.inhand_run), {"run": args.inhand_run}
        space = inhand_space(args.inhand_run)
    elif args.random_actions:
        rng = np.random.default_rng(args.seed)
        act = lambda obs, low, high: rng.uniform(low, high, (len(obs), len(low))).astype(np.float32)  # noqa: E731
        record = {"run": "random actions"}
    else:
        ray.init(num_cpus=2, include_dashboard=False)
        algo, record = train(args)
        act = rllib_mean_action(algo)
    record.update(seed=args.seed, backend=args.backend, observation_space=space)
    for threshold in (0.1, 0.4):
        per_seed = [evaluate(act, args, threshold, s, space) for s in (0, 1, 2)]
        record[f"success_theta_{threshold}"] = per_seed
        print(f"θ̄ = {threshold}: {np.mean(per_seed):.3f} ± {np.std(per_seed, ddof=1):.3f} {per_seed}")
    if algo is not None:
        algo.stop()
        ray.shutdown()
    with open(args.out, "w") as f:
        json.dump(record, f, indent=1)
    print(json.dumps(record))


if __name__ == "__main__":
    main()
