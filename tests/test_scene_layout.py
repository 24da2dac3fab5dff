"""The scene layout and the analytic observation path (pure numpy)."""

from __future__ import annotations

import sys

import numpy as np
import pytest

from nao_observe_env.geometry.analytic import observe_trajectory
from nao_observe_env.geometry.camera import Intrinsics, in_view_mask, project
from nao_observe_env.geometry.layout import DEFAULT_LAYOUT
from nao_observe_env.geometry.primitives import sample_path


def test_robots_fit_the_box_and_face_each_other() -> None:
    lay = DEFAULT_LAYOUT
    p, o = lay.presenter_torso_pose, lay.observer_torso_pose
    assert abs(p[0, 3]) + 0.05 < lay.box_length / 2 and abs(o[0, 3]) + 0.05 < lay.box_length / 2
    assert np.allclose(p[:3, 0] @ o[:3, 0], -1.0)
    assert -0.672 < lay.initial_head_pitch < -0.3


@pytest.mark.parametrize("name", ["cosine", "square", "circle"])
@pytest.mark.parametrize("timing", ["paper", "smooth"])
def test_every_primitive_fully_in_view(name: str, timing: str) -> None:
    intr = Intrinsics.for_resolution((160, 120))
    world = DEFAULT_LAYOUT.presenter_to_world(sample_path(name, timing=timing, dt=0.05))
    px, depth = project(world, DEFAULT_LAYOUT.observer_camera_pose(), intr)
    radius_px = intr.fx * DEFAULT_LAYOUT.ball_radius / depth
    margin = 5.0 + radius_px.max()  # the whole ball plus 5 px
    assert in_view_mask(px, depth, intr, margin=margin).all()


def test_observe_trajectory_shapes_and_seed() -> None:
    uv, vis = observe_trajectory("cosine", rng=np.random.default_rng(3))
    uv2, _ = observe_trajectory("cosine", rng=np.random.default_rng(3))
    assert uv.shape == (400, 2) and uv.dtype == np.float64
    assert vis.shape == (400,) and vis.dtype == bool and vis.all()
    assert np.array_equal(uv, uv2)
    assert ((uv > 0) & (uv < 1)).all()
    clean, _ = observe_trajectory("cosine", noise_std=0.0)
    assert 0 < np.abs(uv - clean).max() < 0.05
    smooth, _ = observe_trajectory("square", timing="smooth", noise_std=0.0, resolution=(320, 240))
    assert smooth.shape == (80, 2)


def test_analytic_path_imports_no_simulator() -> None:
    import subprocess

    code = (
        "import sys, importlib, pkgutil, nao_observe_env.geometry as g, hpcommon.checks\n"
        "for m in pkgutil.walk_packages(g.__path__, 'nao_observe_env.geometry.'):\n"
        "    importlib.import_module(m.name)\n"
        "print(','.join(m for m in ('pybullet', 'cv2', 'torch') if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""
