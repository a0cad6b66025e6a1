"""inhand.ray: two local Ray workers hosting vector envs and a policy return numpy rollouts
(skipped when Ray is not installed; scripts/test_python.sh does not install it)."""

from __future__ import annotations

import numpy as np
import pytest

ray = pytest.importorskip("ray")

import inhand  # noqa: E402
import inhand.ray as ir  # noqa: E402
from conftest import BACKENDS, SHORT, UP_CUBE  # noqa: E402


@pytest.fixture(scope="module")
def local_cluster():
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False, configure_logging=False)
    yield
    ray.shutdown()


def test_two_local_workers_return_numpy_rollouts(local_cluster) -> None:
    kwargs = {"task": "up@cube", "backend": BACKENDS[0], "num_envs": 2, "config": SHORT}
    workers = ir.make_workers(2, policy=str(UP_CUBE), seed=3, **kwargs)
    first = ir.collect(workers, steps=8)
    second = ir.collect(workers, steps=4)  # episodes go on across calls
    assert len(first) == 2
    for batch in first:
        assert batch["obs"].shape == (8, 2, 154) and batch["obs"].dtype == np.float32
        assert batch["actions"].shape == (8, 2, 20) and np.isfinite(batch["actions"]).all()
        assert batch["reward"].shape == (8, 2) and batch["terminated"].dtype == bool
        done = batch["terminated"] | batch["truncated"]
        assert done.any() and np.isfinite(batch["final_obs"][done]).all()
    assert not np.array_equal(first[0]["obs"], first[1]["obs"])  # seeds 3 and 4
    for a, b in zip(first, second):
        np.testing.assert_array_equal(b["obs"][0], a["last_obs"])
    # Worker 0 is the local rollout of seed 3.
    envs = inhand.make_vec(seed=3, num_threads=1, **kwargs)
    obs, _ = envs.reset()
    local, _, _ = ir.rollout(envs, inhand.Policy.load(UP_CUBE, seed=3), 8,
                             np.random.default_rng(3), obs, np.ones(2, dtype=bool))
    for key in ("obs", "actions", "reward", "terminated", "truncated"):
        np.testing.assert_array_equal(local[key], first[0][key], err_msg=key)
    assert ray.get(workers[0].stats.remote())["steps"] == 12 * 2


def test_workers_without_a_policy_take_random_actions(local_cluster) -> None:
    (batch,) = ir.collect(ir.make_workers(1, task="lift@cube", num_envs=1), steps=3)
    assert batch["actions"].shape == (3, 1, 20) and (np.abs(batch["actions"]) <= 1).all()
    with pytest.raises(ValueError, match="num_workers"):
        ir.make_workers(0)
