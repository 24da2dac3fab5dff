"""Right-arm kinematics of the presenter (pure numpy)."""

from __future__ import annotations

import numpy as np
import pytest

from nao_observe_env.geometry.kinematics import (
    ARM_LOWER,
    ARM_UPPER,
    arm_frames,
    ball_positions,
    solve_ik,
)
from nao_observe_env.geometry.primitives import sample_path


def test_tool_point_reach_matches_nao_facts() -> None:
    q = np.random.default_rng(0).uniform(ARM_LOWER, ARM_UPPER, (20000, 5))
    rot, pos = arm_frames(q)[-1]
    grip = pos + rot @ np.array([0.05775, 0.0, -0.01213])
    dist = np.linalg.norm(grip - np.array([0.0, -0.098, 0.1]), axis=1)
    assert dist.min() == pytest.approx(0.138, abs=0.004)
    assert dist.max() == pytest.approx(0.220, abs=0.002)


def test_zero_pose_points_arm_forward() -> None:
    ball = ball_positions(np.zeros((1, 5)))[0]
    assert ball[0] > 0.2 and ball[1] == pytest.approx(-0.113) and ball[2] < 0.1


@pytest.mark.parametrize("name", ["cosine", "square", "circle"])
def test_every_mapped_curve_is_reachable(name: str) -> None:
    targets = sample_path(name, timing="smooth", dt=0.1)
    res = solve_ik(targets, iterations=30)
    assert res.max_error < 2e-4
    assert (res.q >= ARM_LOWER).all() and (res.q <= ARM_UPPER).all()
    assert np.abs(np.diff(res.q, axis=0)).max() < 0.1  # smooth joint trajectories


def test_solve_ik_rejects_bad_input() -> None:
    with pytest.raises(ValueError, match="targets"):
        solve_ik(np.zeros((3, 2)))
    with pytest.raises(ValueError, match="finite"):
        solve_ik(np.full((1, 3), np.nan))
    with pytest.raises(ValueError, match="q0"):
        solve_ik(np.zeros((1, 3)), q0=np.zeros(4))
