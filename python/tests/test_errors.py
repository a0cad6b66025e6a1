"""Bad arguments raise Python exceptions that name the bad value; nothing crashes."""

from __future__ import annotations

import numpy as np
import pytest

import inhand
from inhand import _native
from conftest import UP_CUBE


@pytest.mark.parametrize(
    ("kwargs", "named"),
    [
        ({"task": "sideways@cube"}, "sideways"),
        ({"task": "up@sphere"}, "sphere"),
        ({"task": "up@cube:3"}, "cube"),
        ({"task": "up@egad:many"}, "many"),
        ({"task": "up@egad:999999"}, "999999"),
        ({"backend": "bullet"}, "bullet"),
        ({"preset": "fast"}, "fast"),
        ({"observation_space": "pixels"}, "pixels"),
        ({"config": {"termination.sucess_threshold_rad": 0.2}}, "sucess_threshold_rad"),
        ({"config": {"goals": {"distribution": "sideways"}}}, "sideways"),
        ({"config": {"goals.max_angle_rad": 4.0}}, "goals.max_angle_rad"),
        ({"config": {"termination.max_episode_steps": 0}}, "max_episode_steps"),
        ({"config": {"kind": "lift"}}, "kind"),
        ({"config": {"spawn_square_m": float("nan")}}, "spawn_square_m"),
        ({"config": ["not", "a", "dict"]}, "dict"),
        ({"num_envs": 0}, "num_envs"),
        ({"num_envs": 10**6}, "num_envs"),
        ({"num_threads": 0}, "num_threads"),
        ({"num_threads": 10**4}, "num_threads"),
        ({"seed": -1}, "seed"),
        ({"seed": "zero"}, "zero"),
        ({"task": "pendulum", "config": {"a": 1}}, "pendulum"),
    ],
)
def test_bad_arguments_are_value_errors_naming_the_value(kwargs: dict, named: str) -> None:
    args = {"task": "up@cube", "num_envs": 1, **kwargs}
    with pytest.raises(ValueError, match=named.replace("(", r"\(")):
        inhand.make_vec(**args)


def test_a_backend_not_compiled_in_is_named() -> None:
    if "mujoco" in inhand.compiled_backends():
        pytest.skip("both backends are compiled in")
    with pytest.raises(ValueError, match="mujoco"):
        inhand.make_vec("up@cube", backend="mujoco")


def test_bad_step_and_reset_arguments() -> None:
    envs = inhand.make_vec("up@cube", num_envs=2)
    envs.reset(seed=0)
    with pytest.raises(ValueError, match="shape"):
        envs.step(np.zeros((3, 20), dtype=np.float32))
    with pytest.raises(ValueError, match="shape"):
        envs._env.step(np.zeros((2, 19), dtype=np.float32))
    with pytest.raises(ValueError, match="reset_mask"):
        envs.reset(options={"reset_mask": np.ones(3, bool)})
    with pytest.raises(ValueError, match="reset_mask"):
        envs.reset(options={"reset_mask": np.ones(2, np.int64)})
    with pytest.raises(ValueError, match="unknown reset options"):
        envs.reset(options={"partial": True})
    with pytest.raises(ValueError, match="seed"):
        envs.reset(seed=[1, 2])
    # Still usable afterwards.
    obs, *_ = envs.step(np.zeros((2, 20), dtype=np.float32))
    assert np.isfinite(obs).all()


def test_bad_policy_arguments(tmp_path) -> None:
    with pytest.raises(ValueError, match="no-such-checkpoint"):
        inhand.Policy.load(tmp_path / "no-such-checkpoint")
    (tmp_path / "broken").mkdir()
    (tmp_path / "broken" / "config.json").write_text("{not json")
    with pytest.raises(ValueError, match="config.json"):
        inhand.Policy.load(tmp_path / "broken")
    policy = inhand.Policy.load(UP_CUBE)
    with pytest.raises(ValueError, match="shape"):
        policy.act(np.zeros((2, 51), dtype=np.float32))
    with pytest.raises(ValueError, match="episode_start"):
        policy.act(np.zeros((2, 154), dtype=np.float32), episode_start=np.ones(3, dtype=bool))
    with pytest.raises(ValueError, match="rows"):
        policy.act(np.zeros((0, 154), dtype=np.float32))
    with pytest.raises(ValueError, match="non-finite|NaN|finite"):
        policy.act(np.full((1, 154), np.nan, dtype=np.float32))
    assert policy.act(np.zeros((1, 154), dtype=np.float32)).shape == (1, 20)


def test_bad_helper_arguments(tmp_path) -> None:
    actions = np.zeros((2, 1, 20), dtype=np.float32)
    with pytest.raises(ValueError, match="exactly one"):
        _native.rust_rollout("up@cube", actions=actions, policy=str(UP_CUBE))
    with pytest.raises(ValueError, match="shape"):
        _native.rust_rollout("up@cube", num_envs=2, actions=actions)
    with pytest.raises(ValueError, match="transformer"):
        _native.write_untrained_checkpoint(str(tmp_path), network="transformer")
    with pytest.raises(ValueError, match="states_per_object"):
        _native.seed_state_bank(str(tmp_path / "b.bank"), states_per_object=0)
    with pytest.raises(ValueError, match="sphere"):
        _native.seed_state_bank(str(tmp_path / "b.bank"), objects="sphere")


def test_a_rust_panic_is_a_runtime_error_not_a_crash() -> None:
    with pytest.raises(RuntimeError, match="caught.*boom"):
        _native._panic_for_tests("boom")
    # The interpreter and the module are fine afterwards.
    assert inhand.make_vec("up@cube", num_envs=1).reset(seed=0)[0].shape == (1, 154)


def test_the_rust_side_bench_measures_and_refuses_what_it_cannot_run():
    from inhand import _native

    assert _native.bench_rust_env(task="up", num_envs=2, steps=3, warmup=1) > 0.0
    with pytest.raises(ValueError, match="down-air"):
        _native.bench_rust_env(task="down-air")
    with pytest.raises(ValueError, match="sideways"):
        _native.bench_rust_env(task="sideways")
    with pytest.raises(ValueError, match="num_threads"):
        _native.bench_rust_env(num_threads=0)
