"""Shared fixtures of the inhand Python tests (run by scripts/test_python.sh)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import inhand

REPO = Path(__file__).resolve().parents[2]
UP_CUBE = REPO / "policies" / "up-cube"
UP_CUBE_VISION = REPO / "policies" / "up-cube-vision"
BACKENDS = inhand.compiled_backends()

#: Short episodes so a few steps cross the autoreset (time limit 6 control steps), the goal
#: drawn before the first step (the object settles passively, as in the `paper` preset).
SHORT = {"termination.max_episode_steps": 6, "goals.act_while_settling": False}

needs_mujoco = pytest.mark.skipif(
    "mujoco" not in BACKENDS, reason="the package was built without the MuJoCo backend"
)


@pytest.fixture(params=BACKENDS)
def backend(request: pytest.FixtureRequest) -> str:
    """Every backend compiled into the module."""
    return request.param


def random_actions(steps: int, num_envs: int, seed: int = 0) -> np.ndarray:
    """Uniform actions in [-1, 1], float32 `[steps, num_envs, 20]`."""
    rng = np.random.default_rng(seed)
    return rng.uniform(-1.0, 1.0, size=(steps, num_envs, 20)).astype(np.float32)
