"""The pinhole model of NAO's bottom camera."""

from __future__ import annotations

import math

import numpy as np
import pytest

from nao_observe_env.geometry.camera import (
    Intrinsics,
    camera_pose,
    check_resolution,
    head_camera_pose,
    in_view_mask,
    project,
    project_camera_points,
    projection_matrix,
    rot_z,
    translation,
    view_matrix,
)
from nao_observe_env.geometry.nao_facts import BOTTOM_CAMERA


def test_camera_position_in_torso_at_zero_head() -> None:
    pose = head_camera_pose(0.0, 0.0)
    assert np.allclose(pose[:3, 3], [0.05071, 0.0, 0.14424])
    view = pose[:3, 0]
    assert math.asin(-view[2]) == pytest.approx(0.6929)  # looks 39.7 deg down


def test_head_pitch_adds_to_camera_pitch() -> None:
    view = head_camera_pose(0.3, -0.4)[:3, 0]
    assert math.asin(-view[2]) == pytest.approx(0.6929 - 0.4)
    assert math.atan2(view[1], view[0]) == pytest.approx(0.3)


@pytest.fixture
def cam() -> np.ndarray:
    torso = translation(0.2, -0.1, 0.33) @ np.block(
        [[rot_z(2.0), np.zeros((3, 1))], [np.zeros((1, 3)), np.ones((1, 1))]]
    )
    return camera_pose(0.2, -0.3, torso)


def test_optical_axis_projects_to_centre(cam: np.ndarray) -> None:
    intr = Intrinsics.for_resolution((160, 120))
    point = cam[:3, 3] + 0.7 * cam[:3, 0]
    px, depth = project(point, cam, intr)
    assert np.allclose(px, [80.0, 60.0]) and depth == pytest.approx(0.7)
    pc = (point - cam[:3, 3]) @ cam[:3, :3]
    assert np.allclose(project_camera_points(pc, intr)[0], [80.0, 60.0])


def test_literal_pinhole_reference(cam: np.ndarray) -> None:
    intr = Intrinsics.for_resolution((320, 240))
    rng = np.random.default_rng(0)
    local = np.column_stack([rng.uniform(0.2, 1.0, 5), rng.uniform(-0.2, 0.2, (5, 2))])
    world = local @ cam[:3, :3].T + cam[:3, 3]
    px, _ = project(world, cam, intr)
    fx = 160 / math.tan(math.radians(60.9) / 2)
    fy = 120 / math.tan(math.radians(47.6) / 2)
    for (xc, yc, zc), (x, y) in zip(local, px, strict=True):
        assert x == pytest.approx(160 - fx * yc / xc)
        assert y == pytest.approx(120 - fy * zc / xc)
    assert fx == pytest.approx(272.2, abs=0.1)


def test_fov_edges_map_to_image_edges(cam: np.ndarray) -> None:
    intr = Intrinsics.for_resolution((160, 120))
    th, tv = math.tan(BOTTOM_CAMERA.hfov / 2), math.tan(BOTTOM_CAMERA.vfov / 2)
    local = np.array([[1, th, 0], [1, -th, 0], [1, 0, tv], [1, 0, -tv]], dtype=float)
    px, depth = project(local @ cam[:3, :3].T + cam[:3, 3], cam, intr)
    assert np.allclose(px, [[0, 60], [160, 60], [80, 0], [80, 120]])
    assert in_view_mask(px, depth, intr, margin=-1e-9).all()
    assert not in_view_mask(px, depth, intr, margin=1.0).any()


def test_points_behind_are_masked(cam: np.ndarray) -> None:
    intr = Intrinsics.for_resolution((160, 120))
    px, depth = project(cam[:3, 3] - 0.5 * cam[:3, 0], cam, intr)
    assert depth < 0 and np.isnan(px).all()
    assert not in_view_mask(px, depth, intr)


@pytest.mark.parametrize(
    "res", [(160, 90), (160, 121), (0, 0), (4, 3), "160x120", (160.5, 120), (160.0, 120.0), 5]
)
def test_bad_resolutions_rejected(res: object) -> None:
    with pytest.raises(ValueError, match="resolution"):
        check_resolution(res)  # type: ignore[arg-type]


def test_opengl_matrices_match_projection(cam: np.ndarray) -> None:
    intr = Intrinsics.for_resolution((160, 120))
    view = np.array(view_matrix(cam)).reshape(4, 4).T
    proj = np.array(projection_matrix(intr)).reshape(4, 4).T
    point = cam[:3, 3] + 0.5 * cam[:3, 0] + 0.1 * cam[:3, 1] - 0.05 * cam[:3, 2]
    clip = proj @ view @ np.append(point, 1.0)
    ndc = clip[:3] / clip[3]
    px_gl = [(ndc[0] + 1) / 2 * 160, (1 - ndc[1]) / 2 * 120]
    assert np.allclose(px_gl, project(point, cam, intr)[0])
    with pytest.raises(ValueError, match="near"):
        projection_matrix(intr, near=1.0, far=0.5)


def test_non_finite_head_angles_rejected() -> None:
    with pytest.raises(ValueError, match="head_pitch"):
        head_camera_pose(0.0, float("nan"))


def test_resolution_accepts_numpy_ints() -> None:
    assert check_resolution((np.int64(320), 240)) == (320, 240)
