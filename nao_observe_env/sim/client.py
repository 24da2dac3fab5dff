"""A thin wrapper owning one PyBullet DIRECT client; bodies are looked up by name.

Every PyBullet call of the package goes through here, always with this client's id, so any
number of scenes (one per env, one per worker process) can live side by side.
"""

from __future__ import annotations

import weakref
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pybullet as p

__all__ = ["BulletClient", "RayHit"]

_IDENTITY_QUAT = (0.0, 0.0, 0.0, 1.0)


@dataclass(frozen=True)
class RayHit:
    """First hit of one ray: body name (``None`` for no hit or an unnamed body) and link."""

    body: str | None
    link: int
    fraction: float


def _disconnect(client_id: int) -> None:
    """Disconnect a client id if it is still connected (the finalizer; holds no client)."""
    if p.isConnected(physicsClientId=client_id):
        p.disconnect(physicsClientId=client_id)


class BulletClient:
    """One PyBullet physics client in DIRECT mode (no GUI), rendering with TinyRenderer.

    :meth:`close` disconnects it; so does garbage collection of an unclosed client (a
    :func:`weakref.finalize`), so a dropped env does not leak its physics server.

    :param time_step: physics time step (s) for :meth:`step` (PyBullet's default 1/240 s).
    :param gravity: gravity along z (m/s^2).
    """

    def __init__(self, time_step: float = 1.0 / 240.0, gravity: float = -9.81) -> None:
        self.id: int = p.connect(p.DIRECT)
        if self.id < 0:
            raise RuntimeError("could not connect a PyBullet DIRECT client")
        self._finalizer = weakref.finalize(self, _disconnect, self.id)
        p.setGravity(0.0, 0.0, gravity, physicsClientId=self.id)
        self.time_step = 0.0
        self.set_time_step(time_step)
        self._bodies: dict[str, int] = {}
        self._names: dict[int, str] = {}

    def set_time_step(self, time_step: float) -> None:
        """Set the physics time step (s) of :meth:`step`."""
        if not (isinstance(time_step, int | float) and 0 < time_step < float("inf")):
            raise ValueError(f"time_step must be a positive finite number, got {time_step!r}")
        self.time_step = float(time_step)
        p.setTimeStep(self.time_step, physicsClientId=self.id)

    # -- bodies ---------------------------------------------------------------------------
    @property
    def connected(self) -> bool:
        """Whether the client is still connected."""
        return self.id >= 0 and p.isConnected(physicsClientId=self.id)

    def _register(self, name: str, body_id: int) -> int:
        if name in self._bodies:
            raise ValueError(f"a body named {name!r} already exists")
        self._bodies[name] = body_id
        self._names[body_id] = name
        return body_id

    def body(self, name: str) -> int:
        """PyBullet id of the body called ``name``."""
        try:
            return self._bodies[name]
        except KeyError:
            raise ValueError(f"no body named {name!r}; bodies: {sorted(self._bodies)}") from None

    def load_urdf(
        self,
        name: str,
        path: str,
        position: Sequence[float] = (0.0, 0.0, 0.0),
        orientation: Sequence[float] = _IDENTITY_QUAT,
        *,
        fixed_base: bool = True,
    ) -> int:
        """Load a URDF file as body ``name``."""
        body_id = p.loadURDF(
            path,
            basePosition=position,
            baseOrientation=orientation,
            useFixedBase=fixed_base,
            flags=p.URDF_USE_INERTIA_FROM_FILE,
            physicsClientId=self.id,
        )
        return self._register(name, body_id)

    def create_shape_body(
        self,
        name: str,
        shape: str,
        size: float | Sequence[float],
        position: Sequence[float],
        rgba: Sequence[float],
        *,
        orientation: Sequence[float] = _IDENTITY_QUAT,
        mass: float = 0.0,
        collision: bool = True,
    ) -> int:
        """Create a body from one primitive.

        :param shape: ``"box"`` (``size`` = half extents) or ``"sphere"`` (``size`` = radius).
        :param collision: give it a collision shape (needed for ray tests and contacts).
        """
        if shape == "box":
            geom, kw = p.GEOM_BOX, {"halfExtents": list(size)}  # type: ignore[arg-type]
        elif shape == "sphere":
            geom, kw = p.GEOM_SPHERE, {"radius": float(size)}  # type: ignore[arg-type]
        else:
            raise ValueError(f"shape must be 'box' or 'sphere', got {shape!r}")
        visual = p.createVisualShape(geom, rgbaColor=list(rgba), physicsClientId=self.id, **kw)
        coll = p.createCollisionShape(geom, physicsClientId=self.id, **kw) if collision else -1
        body_id = p.createMultiBody(
            baseMass=mass,
            baseCollisionShapeIndex=coll,
            baseVisualShapeIndex=visual,
            basePosition=list(position),
            baseOrientation=list(orientation),
            physicsClientId=self.id,
        )
        return self._register(name, body_id)

    # -- joints and poses -----------------------------------------------------------------
    def joint_indices(self, name: str) -> dict[str, int]:
        """Joint name -> joint index of body ``name`` (also for fixed joints)."""
        body_id = self.body(name)
        return {
            p.getJointInfo(body_id, j, physicsClientId=self.id)[1].decode(): j
            for j in range(p.getNumJoints(body_id, physicsClientId=self.id))
        }

    def link_indices(self, name: str) -> dict[str, int]:
        """Child-link name -> link index of body ``name``."""
        body_id = self.body(name)
        return {
            p.getJointInfo(body_id, j, physicsClientId=self.id)[12].decode(): j
            for j in range(p.getNumJoints(body_id, physicsClientId=self.id))
        }

    def reset_joints(self, body_id: int, indices: Sequence[int], values: Sequence[float]) -> None:
        """Set joint positions instantly (zero velocity)."""
        p.resetJointStatesMultiDof(
            body_id, list(indices), [[float(v)] for v in values], physicsClientId=self.id
        )

    def joint_positions(self, body_id: int, indices: Sequence[int]) -> np.ndarray:
        """Current joint positions."""
        states = p.getJointStates(body_id, list(indices), physicsClientId=self.id)
        return np.array([s[0] for s in states])

    def position_control(
        self,
        body_id: int,
        indices: Sequence[int],
        targets: Sequence[float],
        forces: Sequence[float],
        max_velocities: Sequence[float],
    ) -> None:
        """Position-control motors towards ``targets`` with torque and velocity limits."""
        for j, target, force, vel in zip(indices, targets, forces, max_velocities, strict=True):
            p.setJointMotorControl2(
                body_id,
                j,
                p.POSITION_CONTROL,
                targetPosition=float(target),
                force=force,
                maxVelocity=vel,
                physicsClientId=self.id,
            )

    def link_pose(self, body_id: int, link: int) -> tuple[np.ndarray, np.ndarray]:
        """World position (3,) and 3x3 rotation of a link frame (forward kinematics)."""
        state = p.getLinkState(
            body_id, link, computeForwardKinematics=True, physicsClientId=self.id
        )
        rot = np.array(p.getMatrixFromQuaternion(state[5])).reshape(3, 3)
        return np.array(state[4]), rot

    def set_base_pose(
        self, body_id: int, position: Sequence[float], orientation: Sequence[float] = _IDENTITY_QUAT
    ) -> None:
        """Move a body's base instantly."""
        p.resetBasePositionAndOrientation(
            body_id, list(position), list(orientation), physicsClientId=self.id
        )

    def set_colour(self, body_id: int, rgba: Sequence[float], link: int = -1) -> None:
        """Change a body's (link's) visual colour."""
        p.changeVisualShape(body_id, link, rgbaColor=list(rgba), physicsClientId=self.id)

    def disable_collisions(self, body_a: int, body_b: int) -> None:
        """No contacts between any link of ``body_a`` and any link of ``body_b`` (ray tests
        still see both)."""
        links_a = range(-1, p.getNumJoints(body_a, physicsClientId=self.id))
        links_b = range(-1, p.getNumJoints(body_b, physicsClientId=self.id))
        for la in links_a:
            for lb in links_b:
                p.setCollisionFilterPair(body_a, body_b, la, lb, 0, physicsClientId=self.id)

    def step(self) -> None:
        """Advance the physics by one time step."""
        p.stepSimulation(physicsClientId=self.id)

    # -- sensing --------------------------------------------------------------------------
    def render(
        self,
        width: int,
        height: int,
        view: Sequence[float],
        projection: Sequence[float],
        light_direction: Sequence[float] = (0.0, 0.0, 1.0),
    ) -> np.ndarray:
        """Render an RGB uint8 image (height, width, 3) with TinyRenderer, row 0 at the top."""
        _, _, rgba, _, _ = p.getCameraImage(
            width,
            height,
            viewMatrix=view,
            projectionMatrix=projection,
            lightDirection=list(light_direction),
            lightAmbientCoeff=0.6,
            lightDiffuseCoeff=0.45,
            lightSpecularCoeff=0.0,
            shadow=0,
            renderer=p.ER_TINY_RENDERER,
            flags=p.ER_NO_SEGMENTATION_MASK,
            physicsClientId=self.id,
        )
        return np.asarray(rgba, dtype=np.uint8).reshape(height, width, 4)[:, :, :3]

    def ray_test(self, starts: np.ndarray, ends: np.ndarray) -> list[RayHit]:
        """First hit of each ray ``starts[i] -> ends[i]`` (rays (N, 3))."""
        results = p.rayTestBatch(
            np.asarray(starts, dtype=float).tolist(),
            np.asarray(ends, dtype=float).tolist(),
            physicsClientId=self.id,
        )
        return [RayHit(self._names.get(r[0]), r[1], r[2]) for r in results]

    # -- state ----------------------------------------------------------------------------
    def save_state(self) -> int:
        """Save the whole simulation state in memory; returns its id."""
        return p.saveState(physicsClientId=self.id)

    def restore_state(self, state_id: int) -> None:
        """Restore a state saved with :meth:`save_state`."""
        p.restoreState(stateId=state_id, physicsClientId=self.id)

    def close(self) -> None:
        """Disconnect the client (idempotent)."""
        self._finalizer()
        self.id = -1
