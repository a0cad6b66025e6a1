"""Vector-env semantics: spaces, same-step autoreset with final observations and infos, masks,
terminated vs truncated, seeds."""

from __future__ import annotations

import threading

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode, SyncVectorEnv
from gymnasium.wrappers.vector import RecordEpisodeStatistics

import inhand
from conftest import SHORT, random_actions


def check_masks(info: dict, num_envs: int) -> None:
    """Every key has a boolean mask `_key` of one entry per instance (nested dicts too)."""
    for key, value in info.items():
        if key.startswith("_"):
            continue
        mask = info[f"_{key}"]
        assert mask.dtype == bool and mask.shape == (num_envs,), key
        if isinstance(value, dict):
            check_masks(value, num_envs)
        else:
            assert len(value) == num_envs, key


def test_spaces_are_float32_boxes(backend: str) -> None:
    for space, dim in (("full", 154), ("reduced", 51), ("full_goal_error", 159)):
        envs = inhand.make_vec("up@cube", backend=backend, num_envs=2, observation_space=space)
        assert envs.single_observation_space == gym.spaces.Box(-np.inf, np.inf, (dim,), np.float32)
        assert envs.single_action_space == gym.spaces.Box(-1.0, 1.0, (20,), np.float32)
        assert envs.observation_space.shape == (2, dim)
        assert envs.action_space.shape == (2, 20)
        assert envs.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP
        obs, info = envs.reset(seed=0)
        assert obs.dtype == np.float32 and obs.shape == (2, dim)
        assert envs.observation_space.contains(obs)
        check_masks(info, 2)


SMALL_CAMERAS = {
    "points": {
        "width_px": 80,
        "height_px": 60,
        "cloud": {"scene_points": 2000, "goal_points": 500, "voxel_m": 0.006},
    }
}


def test_the_points_space_gives_the_vector_and_the_voxel_clouds(backend: str) -> None:
    def make() -> inhand.InhandVectorEnv:
        return inhand.make_vec(
            "up@cube", backend=backend, num_envs=2, observation_space="points", config=SMALL_CAMERAS
        )

    envs = make()
    assert envs.observation_space_name == "points"
    assert envs.single_observation_space.shape == (44,)
    obs, _ = envs.reset(seed=3)
    assert obs.shape == (2, 44)
    clouds = envs.voxel_clouds()
    assert len(clouds) == 2
    for cloud in clouds:
        coords, features = cloud["coords"], cloud["features"]
        assert coords.dtype == np.int32 and coords.shape[1] == 3 and len(coords) > 100
        assert features.dtype == np.float32 and features.shape == (len(coords), 5)
        goal = features[:, 4]
        assert 0 < goal.sum() < len(goal), "scene and goal voxels are both there"
        assert cloud["voxel_m"] == pytest.approx(0.006)
    # Same seed, same clouds; a step changes what the cameras see.
    again = make()
    again.reset(seed=3)
    np.testing.assert_array_equal(again.voxel_clouds()[0]["coords"], clouds[0]["coords"])
    envs.step(np.ones((2, 20), dtype=np.float32))
    after = envs.voxel_clouds()[0]["coords"]
    assert after.shape != clouds[0]["coords"].shape or (after != clouds[0]["coords"]).any()
    with pytest.raises(ValueError, match="observation_space=\"points\""):
        inhand.make_vec("up@cube", backend=backend, num_envs=1).voxel_clouds()


def test_a_masked_reset_restarts_only_the_chosen_rows(backend: str) -> None:
    n = 3
    envs = inhand.make_vec("up@cube", backend=backend, num_envs=n, seed=1)
    envs.reset(seed=1)
    for actions in random_actions(8, n):
        before, *_ = envs.step(actions)
    mask = np.array([False, True, False])
    obs, info = envs.reset(seed=5, options={"reset_mask": mask})
    check_masks(info, n)
    assert (info["_object_id"] == mask).all()
    reference = inhand.make_vec("up@cube", backend=backend, num_envs=n, seed=1)
    fresh, _ = reference.reset(seed=5)
    np.testing.assert_array_equal(obs[1], fresh[1])
    np.testing.assert_array_equal(obs[[0, 2]], before[[0, 2]])


def test_same_step_autoreset_gives_final_obs_and_final_info(backend: str) -> None:
    n = 4
    envs = inhand.make_vec("up@cube", backend=backend, num_envs=n, seed=1, config=SHORT)
    obs, _ = envs.reset(seed=1)
    returns, lengths, ended = np.zeros(n), np.zeros(n, dtype=int), 0
    for actions in random_actions(14, n):
        obs, reward, terminated, truncated, info = envs.step(actions)
        assert reward.dtype == np.float32 and terminated.dtype == bool and truncated.dtype == bool
        assert obs.dtype == np.float32 and np.isfinite(obs).all()
        check_masks(info, n)
        returns += reward
        lengths += 1
        done = terminated | truncated
        # The time limit is a truncation, a fall a termination: never both.
        assert not (terminated & truncated).any()
        assert (lengths[truncated] == 6).all() and (lengths[~done] < 6).all()
        if not done.any():
            assert "final_obs" not in info and "final_info" not in info
            assert info["_rotation_error"].all() and (info["rotation_error"] >= 0).all()
            continue
        ended += int(done.sum())
        final = info["final_info"]
        assert (info["_final_obs"] == done).all() and (info["_final_info"] == done).all()
        assert info["final_obs"].dtype == object
        for i in range(n):
            if done[i]:
                f = info["final_obs"][i]
                assert f.dtype == np.float32 and f.shape == (154,)
                # The returned observation starts the next episode.
                assert not np.array_equal(f, obs[i])
                assert final["episode"]["l"][i] == lengths[i]
                assert final["episode"]["r"][i] == pytest.approx(returns[i], rel=1e-5, abs=1e-5)
                if terminated[i]:
                    assert final["fell"][i] or final["success"][i]
                if final["fell"][i]:
                    assert terminated[i]
            else:
                assert info["final_obs"][i] is None
        # The top-level info of a finished instance is its reset's: no step values.
        assert not (info.get("_success", np.zeros(n, bool)) & done).any()
        assert info["_object_id"].all()
        assert (final["_episode"] == done).all() and (final["_rotation_error"] == done).all()
        returns[done], lengths[done] = 0.0, 0
    assert ended >= n  # every instance crossed at least one time limit


def test_the_rotation_error_is_masked_until_the_goal_is_drawn(backend: str) -> None:
    """With the `default` preset the policy acts while the object settles (20 steps for `up`):
    no goal, so no rotation error, until those steps of an episode are over."""
    n = 4
    envs = inhand.make_vec("up@cube", backend=backend, num_envs=n, seed=0)
    settle = envs.task_config["goals"]["settle_steps"]
    assert envs.task_config["goals"]["act_while_settling"] and settle > 0
    envs.reset(seed=0)
    zeros = np.zeros((n, 20), dtype=np.float32)
    length = np.zeros(n, dtype=int)
    seen = np.zeros(n, dtype=bool)
    for _ in range(settle + 10):
        _, _, terminated, truncated, info = envs.step(zeros)
        length += 1
        done = terminated | truncated
        present = info.get("_rotation_error", np.zeros(n, bool))
        assert not (present & (length < settle)).any(), length
        later = ~done & (length > settle)
        assert present[later].all(), length
        assert np.isfinite(info.get("rotation_error", np.zeros(n))).all()
        seen |= present
        length[done] = 0
    assert seen.any()


def test_info_layout_matches_gymnasiums_sync_vector_env() -> None:
    """The same keys, dtypes and masks as Gymnasium's own SAME_STEP implementation."""
    ours = inhand.make_vec("up@cube", num_envs=2, config={"termination.max_episode_steps": 2})
    sync = SyncVectorEnv(
        [lambda: inhand.InhandEnv("up@cube", config={"termination.max_episode_steps": 2})] * 2,
        autoreset_mode=AutoresetMode.SAME_STEP,
    )
    zeros = np.zeros((2, 20), dtype=np.float32)
    for env in (ours, sync):
        env.reset(seed=0)
    for _ in range(2):
        a = ours.step(zeros)
        b = sync.step(zeros)
    info_a, info_b = a[4], b[4]
    assert (a[2] | a[3]).all() and (b[2] | b[3]).all()

    def layout(info: dict) -> dict:
        return {
            k: (layout(v) if isinstance(v, dict) else (np.asarray(v).dtype.kind, np.shape(v)))
            for k, v in info.items()
        }

    assert layout(info_a) == layout(info_b)


def test_record_episode_statistics_sees_the_same_returns() -> None:
    envs = RecordEpisodeStatistics(inhand.make_vec("up@cube", num_envs=3, config=SHORT))
    envs.reset(seed=5)
    compared = 0
    for actions in random_actions(13, 3, seed=2):
        *_, info = envs.step(actions)
        if "final_info" in info:
            ours = info["final_info"]["episode"]
            np.testing.assert_allclose(info["episode"]["r"], ours["r"], rtol=1e-5, atol=1e-6)
            np.testing.assert_array_equal(info["episode"]["l"], ours["l"])
            compared += 1
    assert compared >= 2


def test_seeds() -> None:
    envs = inhand.make_vec("up@cube", num_envs=3, seed=7)
    first, _ = envs.reset()
    again, _ = envs.reset(seed=7)
    np.testing.assert_array_equal(first, again)
    other, _ = envs.reset(seed=8)
    assert not np.array_equal(first, other)
    # Instances draw from different streams of the base seed.
    assert not np.array_equal(first[0], first[1])
    fresh, _ = envs.reset()  # a new base seed from np_random, reproducibly
    twin = inhand.make_vec("up@cube", num_envs=3, seed=7)
    twin.reset()
    twin.reset(seed=8)
    np.testing.assert_array_equal(fresh, twin.reset()[0])
    listed, _ = envs.reset(seed=[7, 7, 7])
    np.testing.assert_array_equal(listed, first)


def test_non_finite_actions_are_zeroed_and_counted() -> None:
    envs = inhand.make_vec("up@cube", num_envs=2)
    envs.reset(seed=0)
    actions = np.zeros((2, 20), dtype=np.float32)
    actions[0, :3] = np.nan
    obs, *_ = envs.step(actions)
    assert np.isfinite(obs).all() and envs.stats()["nan_actions"] == 3


def test_threads_may_step_separate_envs_concurrently() -> None:
    """The GIL is released while Rust steps: two Python threads stepping two envs at once give
    the same numbers as stepping them one after the other."""
    actions = random_actions(8, 2, seed=4)

    def run(out: list) -> None:
        env = inhand.make_vec("up@cube", num_envs=2, seed=3, num_threads=1)
        obs, _ = env.reset()
        for a in actions:
            obs, *_ = env.step(a)
        out.append(obs)

    results: list = []
    threads = [threading.Thread(target=run, args=(results,)) for _ in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    alone: list = []
    run(alone)
    assert len(results) == 2
    for r in results:
        np.testing.assert_array_equal(r, alone[0])
