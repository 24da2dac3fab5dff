"""Architectural rules that hold for the whole code base."""

from __future__ import annotations

import subprocess
import sys

FORBIDDEN = ("gymnasium", "gym", "pybullet", "stable_baselines3", "nao_observe_env", "cv2")


def test_hprnnpb_imports_no_simulator_or_rl_stack() -> None:
    code = (
        "import sys, importlib, pkgutil, hprnnpb\n"
        "for m in pkgutil.walk_packages(hprnnpb.__path__, 'hprnnpb.'):\n"
        "    importlib.import_module(m.name)\n"
        f"bad = sorted(m for m in {FORBIDDEN!r} if m in sys.modules)\n"
        "print(','.join(bad))\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    ).stdout.strip()
    assert out == "", f"hprnnpb pulled in {out}"
