"""The one adapter to pybullet: a physics session in plain numbers, nothing of pybullet leaks out.

Every call names its physics client, so several worlds can live in one process (tests do that).
The rest of sim_world speaks to pybullet only through `BulletSession`; bodies are ints, poses are
planar ``(x, y, yaw)`` floats and ray results numpy arrays.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from bus.errors import BackendUnavailableError

FloatArray = NDArray[np.float64]


def _import_pybullet_quietly() -> None:
    """Import pybullet with its "pybullet build time" banner (C code, on stderr) silenced."""
    sys.stderr.flush()
    saved = os.dup(2)
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 2)
        import pybullet  # noqa: F401
    finally:
        os.dup2(saved, 2)
        os.close(saved)
        os.close(devnull)


_import_pybullet_quietly()
import pybullet as pb  # noqa: E402  (imported just above, without the banner)


class BulletSession:
    """One pybullet physics client (DIRECT by default, the GUI on request).

    Args:
        gui: Open the pybullet window instead of running headless.
        time_step: Physics step, seconds (1/240 s is pybullet's own default).
        solver_iterations: Constraint solver iterations per step; 10 keeps wheel contacts stable
            and is several times cheaper than pybullet's default of 50.
    """

    def __init__(
        self, *, gui: bool = False, time_step: float = 1.0 / 240.0, solver_iterations: int = 10
    ) -> None:
        if gui and sys.platform.startswith("linux") and not (
                os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
            # pybullet's GUI would exit the whole process (status 1) without a display.
            raise BackendUnavailableError("--gui needs a display (DISPLAY is not set); "
                                          "leave out --gui to run headless")
        mode = pb.GUI if gui else pb.DIRECT
        cid = pb.connect(mode)
        if cid < 0:
            raise BackendUnavailableError(
                "pybullet could not open its " + ("GUI window (is there a display?)" if gui
                                                  else "DIRECT session")
            )
        self._cid = cid
        self.gui = gui
        self.time_step = time_step
        pb.setGravity(0.0, 0.0, -9.81, physicsClientId=cid)
        pb.setTimeStep(time_step, physicsClientId=cid)
        pb.setPhysicsEngineParameter(numSolverIterations=solver_iterations, physicsClientId=cid)
        if gui:
            pb.configureDebugVisualizer(pb.COV_ENABLE_GUI, 0, physicsClientId=cid)
        self._debug_lines: list[int] = []

    # --- lifetime ------------------------------------------------------------------------------

    def close(self) -> None:
        """Disconnect (idempotent)."""
        if self._cid >= 0:
            try:
                pb.disconnect(physicsClientId=self._cid)
            finally:
                self._cid = -1

    @property
    def connected(self) -> bool:
        """True until `close`."""
        return bool(self._cid >= 0)

    def body_count(self) -> int:
        """Bodies in the world (a reset must not change it: bodies are moved, never reloaded)."""
        return int(pb.getNumBodies(physicsClientId=self._cid))

    def __enter__(self) -> BulletSession:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # --- building --------------------------------------------------------------------------------

    def add_ground(self, friction: float = 1.0) -> int:
        """An infinite static plane at z = 0."""
        shape = pb.createCollisionShape(pb.GEOM_PLANE, physicsClientId=self._cid)
        body = int(pb.createMultiBody(0.0, shape, physicsClientId=self._cid))
        pb.changeDynamics(body, -1, lateralFriction=friction, physicsClientId=self._cid)
        return body

    def add_static_boxes(
        self,
        centers: FloatArray,
        half_extents: FloatArray,
        rgba: tuple[float, float, float, float] = (0.75, 0.75, 0.72, 1.0),
    ) -> int:
        """One static body made of many boxes, as a single triangle mesh.

        A triangle mesh rather than a compound of box shapes because pybullet ray-casts against
        triangles (a BVH with exact ray-triangle tests) several times faster than against boxes
        (a convex cast per ray), and the lidar casts 3,600 rays per simulated second.

        Args:
            centers: Box centres, shape (n, 3), metres.
            half_extents: Box half sizes, shape (n, 3), metres.
            rgba: Colour, used only by the GUI.

        Returns:
            The body id, or -1 when there are no boxes.
        """
        if int(centers.shape[0]) == 0:
            return -1
        vertices, indices = box_mesh(centers, half_extents)
        return self._static_mesh(vertices, indices, rgba, (0.0, 0.0, 0.0))

    def add_kinematic_prism(
        self,
        radius: float,
        height: float,
        sides: int = 8,
        rgba: tuple[float, float, float, float] = (0.85, 0.2, 0.2, 1.0),
    ) -> int:
        """A massless (kinematic) upright prism (a person), moved only by `move_kinematic`."""
        ang = 2.0 * np.pi * np.arange(sides) / sides
        ring = np.stack([radius * np.cos(ang), radius * np.sin(ang)], axis=1)
        bottom = np.hstack([ring, np.full((sides, 1), -height / 2.0)])
        top = np.hstack([ring, np.full((sides, 1), height / 2.0)])
        vertices = np.vstack([bottom, top, [[0.0, 0.0, -height / 2.0], [0.0, 0.0, height / 2.0]]])
        idx: list[int] = []
        for k in range(sides):
            k1 = (k + 1) % sides
            idx += [k, k1, sides + k1, k, sides + k1, sides + k]
            idx += [2 * sides, k1, k, 2 * sides + 1, sides + k, sides + k1]
        return self._static_mesh(vertices, np.array(idx, dtype=np.int64), rgba,
                                 (0.0, 0.0, height / 2.0))

    def _static_mesh(self, vertices: FloatArray, indices: NDArray[np.int64],
                     rgba: tuple[float, float, float, float],
                     position: tuple[float, float, float]) -> int:
        verts = vertices.astype(float).tolist()
        idx = [int(i) for i in indices]
        shape = pb.createCollisionShape(pb.GEOM_MESH, vertices=verts, indices=idx,
                                        physicsClientId=self._cid)
        visual = -1
        if self.gui:
            visual = pb.createVisualShape(pb.GEOM_MESH, vertices=verts, indices=idx,
                                          rgbaColor=list(rgba), physicsClientId=self._cid)
        return int(pb.createMultiBody(0.0, shape, visual, basePosition=list(position),
                                      physicsClientId=self._cid))

    def load_urdf(self, path: Path, x: float, y: float, z: float, yaw: float) -> int:
        """Load a URDF body (inertia taken from the file) at a planar pose."""
        quat = pb.getQuaternionFromEuler((0.0, 0.0, yaw))
        return int(
            pb.loadURDF(str(path), [x, y, z], quat, flags=pb.URDF_USE_INERTIA_FROM_FILE,
                        physicsClientId=self._cid)
        )

    def set_friction(
        self, body: int, link: int, lateral: float, spinning: float = 0.0, rolling: float = 0.0
    ) -> None:
        """Contact friction of one link (-1 is the base)."""
        pb.changeDynamics(body, link, lateralFriction=lateral, spinningFriction=spinning,
                          rollingFriction=rolling, physicsClientId=self._cid)

    # --- state -----------------------------------------------------------------------------------

    def set_pose2d(self, body: int, x: float, y: float, z: float, yaw: float) -> None:
        """Teleport a body to a planar pose and zero its velocity."""
        quat = pb.getQuaternionFromEuler((0.0, 0.0, yaw))
        pb.resetBasePositionAndOrientation(body, [x, y, z], quat, physicsClientId=self._cid)
        pb.resetBaseVelocity(body, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0], physicsClientId=self._cid)

    def move_kinematic(self, body: int, x: float, y: float, z: float) -> None:
        """Move a kinematic body (orientation kept upright)."""
        pb.resetBasePositionAndOrientation(body, [x, y, z], [0.0, 0.0, 0.0, 1.0],
                                           physicsClientId=self._cid)

    def pose2d(self, body: int) -> tuple[float, float, float]:
        """Planar pose ``(x, y, yaw)`` of a body's base."""
        pos, quat = pb.getBasePositionAndOrientation(body, physicsClientId=self._cid)
        yaw = pb.getEulerFromQuaternion(quat)[2]
        return float(pos[0]), float(pos[1]), float(yaw)

    def reset_joints(self, body: int, joints: tuple[int, ...]) -> None:
        """Put joints back to angle 0 at rest."""
        for j in joints:
            pb.resetJointState(body, j, 0.0, 0.0, physicsClientId=self._cid)

    def set_joint_velocities(
        self, body: int, joints: tuple[int, ...], velocities: tuple[float, ...], max_force: float
    ) -> None:
        """Velocity-controlled motors on joints (rad/s), each limited to `max_force` (N m)."""
        pb.setJointMotorControlArray(
            body, list(joints), pb.VELOCITY_CONTROL, targetVelocities=list(velocities),
            forces=[max_force] * len(joints), physicsClientId=self._cid,
        )

    def hold_joint_positions(
        self, body: int, joints: tuple[int, ...], positions: tuple[float, ...], max_force: float
    ) -> None:
        """Position-controlled motors holding joints at `positions` (rad), at most `max_force`."""
        pb.setJointMotorControlArray(
            body, list(joints), pb.POSITION_CONTROL, targetPositions=list(positions),
            forces=[max_force] * len(joints), physicsClientId=self._cid,
        )

    def joint_positions(self, body: int, joints: tuple[int, ...]) -> FloatArray:
        """Joint angles, radians (continuous joints are not wrapped)."""
        states = pb.getJointStates(body, list(joints), physicsClientId=self._cid)
        return np.array([s[0] for s in states], dtype=float)

    def step(self, n: int = 1) -> None:
        """Advance physics by `n` fixed steps."""
        cid = self._cid
        for _ in range(n):
            pb.stepSimulation(physicsClientId=cid)

    # --- sensing ---------------------------------------------------------------------------------

    def ray_batch(self, starts: FloatArray, ends: FloatArray) -> tuple[FloatArray, NDArray[
            np.int64]]:
        """Cast rays; returns the hit fraction along each ray (1.0 = no hit) and the body hit.

        Args:
            starts: Ray starts, shape (n, 3), metres.
            ends: Ray ends, shape (n, 3), metres.

        Returns:
            ``(fractions, bodies)``: float array in [0, 1] and int array (-1 where nothing hit).
        """
        results = pb.rayTestBatch(starts.tolist(), ends.tolist(), numThreads=1,
                                  physicsClientId=self._cid)
        fractions = np.fromiter((r[2] for r in results), dtype=float, count=len(results))
        bodies = np.fromiter((r[0] for r in results), dtype=np.int64, count=len(results))
        return fractions, bodies

    def ray_batch_from_body(self, body: int, starts: list[list[float]],
                            ends: list[list[float]]) -> NDArray[np.float64]:
        """Cast rays given in a body's base frame (a sensor mounted on it): hit fractions.

        The rays move and tilt with the body, and pybullet transforms them itself, so the caller
        keeps one list of local rays for every sweep.
        """
        results = pb.rayTestBatch(starts, ends, parentObjectUniqueId=body, parentLinkIndex=-1,
                                  numThreads=1, physicsClientId=self._cid)
        return np.fromiter((r[2] for r in results), dtype=float, count=len(results))

    def draw_segments(self, starts: FloatArray, ends: FloatArray,
                      rgb: tuple[float, float, float] = (0.1, 0.8, 0.1)) -> None:
        """Draw (or redraw in place) debug line segments; a no-op without the GUI."""
        if not self.gui:
            return
        cid = self._cid
        for i in range(starts.shape[0]):
            a, b = starts[i].tolist(), ends[i].tolist()
            if i < len(self._debug_lines):
                self._debug_lines[i] = pb.addUserDebugLine(
                    a, b, list(rgb), 1.0, replaceItemUniqueId=self._debug_lines[i],
                    physicsClientId=cid)
            else:
                self._debug_lines.append(pb.addUserDebugLine(a, b, list(rgb), 1.0,
                                                             physicsClientId=cid))

    def look_at(self, x: float, y: float, distance: float) -> None:
        """Point the GUI camera at a spot from above; a no-op without the GUI."""
        if self.gui:
            pb.resetDebugVisualizerCamera(distance, 0.0, -70.0, [x, y, 0.0],
                                          physicsClientId=self._cid)


_CORNERS = np.array([[sx, sy, sz] for sz in (-1, 1) for sy in (-1, 1) for sx in (-1, 1)], float)
_FACES = np.array([(0, 2, 1), (1, 2, 3), (4, 5, 6), (5, 7, 6), (0, 1, 4), (1, 5, 4), (2, 6, 3),
                   (3, 6, 7), (0, 4, 2), (2, 4, 6), (1, 3, 5), (3, 7, 5)], dtype=np.int64)


def box_mesh(centers: FloatArray, half_extents: FloatArray) -> tuple[FloatArray, NDArray[
        np.int64]]:
    """Vertices (8 per box) and triangle indices (12 per box) of axis-aligned boxes."""
    n = int(centers.shape[0])
    verts = centers[:, None, :] + _CORNERS[None, :, :] * half_extents[:, None, :]
    idx = _FACES[None, :, :] + 8 * np.arange(n)[:, None, None]
    return verts.reshape(-1, 3), idx.reshape(-1)
