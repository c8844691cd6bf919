"""The pybullet office: walls extruded from the map grid, the robot, walkers; stepped in periods.

Built once from an `OfficeMap` (the same file the grid simulator reads): wall cells are merged
into a few boxes and extruded into one static compound body, the grid's edge is walled in, each
walker is a kinematic cylinder and the robot is the URDF of `sim_world.robot`. `reset` moves
bodies; nothing is ever reloaded (pybullet leaks memory on repeated loads).

The world advances in control periods (default 1/20 s = 12 physics steps at 240 Hz): each
`advance` applies the current drive command, steps physics, moves the walkers and returns the
period's messages (`Odom` every period, `Scan` at 10 Hz, `Truth`/`Clock` at 10 Hz, `Walkers` at
2 Hz) as bus message values. It never reads a wall clock: sim time is steps times the time step.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from bus.errors import MapError
from bus.messages import Clock, Odom, Scan, Truth, Walkers
from sim_world.bullet import BulletSession
from sim_world.office_map import Cell, OfficeMap
from sim_world.robot import Robot, RobotSpec
from sim_world.walkers import HIDDEN_Z, WalkerField, WalkerSettings

ARRIVE_RADIUS = 0.08
"""Distance from a cell centre within which the robot counts as arrived there (metres)."""
DRIVE_OFF_RADIUS = 0.15
"""A forward drive that starts within this distance of the attempt's cell centre is the
attempt's move (metres)."""
DRIVE_OFF_PAST = 0.01
"""How far past the centre, along its heading, the robot must be to have driven off (metres)."""


@dataclass(frozen=True, slots=True)
class WorldSettings:
    """Rates and geometry of the pybullet world."""

    physics_hz: int = 240
    """Physics steps per simulated second."""
    control_hz: int = 20
    """Control periods per second: odometry is published and commands applied at this rate."""
    scan_hz: int = 10
    """Lidar sweeps per second (must divide `control_hz`)."""
    truth_hz: int = 10
    """`Truth` and `Clock` messages per second (must divide `control_hz`)."""
    walkers_hz: int = 2
    """`Walkers` messages per second (must divide `control_hz`)."""
    wall_height: float = 1.0
    """Height of the extruded walls, metres."""
    robot: RobotSpec = field(default_factory=RobotSpec)
    """The robot and its lidar."""
    walkers: WalkerSettings = field(default_factory=WalkerSettings)
    """Walker shape and behaviour."""

    def __post_init__(self) -> None:
        for name in ("scan_hz", "truth_hz", "walkers_hz"):
            rate = getattr(self, name)
            if rate < 1 or self.control_hz % rate:
                raise ValueError(f"{name}={rate} must divide control_hz={self.control_hz}")
        if self.physics_hz % self.control_hz:
            raise ValueError(f"control_hz={self.control_hz} must divide physics_hz")


@dataclass(frozen=True, slots=True)
class Frame:
    """What one control period produced (scan, truth, clock and walkers only on their ticks)."""

    odom: Odom
    scan: Scan | None
    truth: Truth | None
    clock: Clock | None
    walkers: Walkers | None
    scan_ranges: np.ndarray | None = None
    """The scan's ranges as a float32 array (the values of ``scan.ranges``), for publishers
    that encode arrays (ROS 2's LaserScan) without going through the tuple."""


def wall_box_arrays(office: OfficeMap, height: float) -> tuple[np.ndarray, np.ndarray]:
    """Box centres and half extents (n, 3) of the merged wall cells plus a ring around the grid."""
    s = office.cell_size
    rects = list(office.wall_boxes())
    w, h = office.width, office.height
    rects += [(-1, -1, w, -1), (-1, h, w, h), (-1, 0, -1, h - 1), (w, 0, w, h - 1)]
    r = np.array(rects, dtype=float)
    centres = np.stack([(r[:, 0] + r[:, 2] + 1.0) * 0.5 * s, (r[:, 1] + r[:, 3] + 1.0) * 0.5 * s,
                        np.full(len(r), height / 2.0)], axis=1)
    half = np.stack([(r[:, 2] - r[:, 0] + 1.0) * 0.5 * s, (r[:, 3] - r[:, 1] + 1.0) * 0.5 * s,
                     np.full(len(r), height / 2.0)], axis=1)
    return centres, half


class OfficeWorld:
    """The physical office world.

    Args:
        office: The map.
        rng: Generator of every random draw (odometry and lidar noise, walkers).
        gui: Open the pybullet window.
        settings: Rates and geometry.
        start: Start cell (default: the shop's anchor); the robot faces +x.
    """

    def __init__(self, office: OfficeMap, rng: np.random.Generator, *, gui: bool = False,
                 settings: WorldSettings | None = None, start: Cell | None = None) -> None:
        self.office = office
        self.settings = settings or WorldSettings()
        st = self.settings
        if office.cell_size < 2.0 * st.robot.radius + 0.05:
            raise MapError(f"{office.source or office.name}: cell_size {office.cell_size} m is "
                           f"too small for a robot of radius {st.robot.radius} m")
        self.session = BulletSession(gui=gui, time_step=1.0 / st.physics_hz)
        try:
            self.session.add_ground(friction=1.0)
            centres, half = wall_box_arrays(office, st.wall_height)
            self.walls_body = self.session.add_static_boxes(centres, half)
            self.wall_box_count = int(centres.shape[0])
            self.walkers = WalkerField(office, rng, st.walkers)
            self._walker_bodies = [
                self.session.add_kinematic_prism(st.walkers.radius, st.walkers.height)
                for _ in self.walkers.areas
            ]
            cell = start if start is not None else office.shop.anchor
            x, y = office.cell_center(cell)
            self.robot = Robot(self.session, st.robot, rng, x, y, 0.0)
        except BaseException:
            self.session.close()
            raise
        self.steps = 0
        self._period = 0
        self._steps_per_period = st.physics_hz // st.control_hz
        self._cmd = (0.0, 0.0)
        self._placed = np.full((len(self._walker_bodies), 3), 1e9)  # nothing placed yet
        self._place_walkers()
        if gui:
            self.session.look_at(office.width * office.cell_size / 2.0,
                                 office.height * office.cell_size / 2.0,
                                 max(office.width, office.height) * office.cell_size)

    @property
    def time(self) -> float:
        """Simulated seconds since the world was built."""
        return self.steps / self.settings.physics_hz

    def close(self) -> None:
        """Release the physics session."""
        self.session.close()

    def __enter__(self) -> OfficeWorld:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def reset(self, cell: Cell | None = None, theta: float = 0.0) -> None:
        """Put the robot at rest in a cell (default: the shop anchor); walkers restart patrols."""
        cell = cell if cell is not None else self.office.shop.anchor
        if not self.office.is_free(cell):
            raise MapError(f"{self.office.source or self.office.name}: reset cell {cell} is "
                           "not a free cell")
        x, y = self.office.cell_center(cell)
        self.robot.reset(x, y, theta)
        self._cmd = (0.0, 0.0)
        self.walkers.reset()
        self._place_walkers()

    def command(self, v: float, omega: float) -> None:
        """Set the drive command (m/s, rad/s) for the following periods.

        Also tells the walkers when the robot sets off from rest (see `sim_world.walkers`).
        """
        prev = self._cmd
        self._cmd = (float(v), float(omega))
        if prev == (0.0, 0.0) and self._cmd != (0.0, 0.0):
            x, y, _ = self.robot.truth()
            self.walkers.robot_sets_off(self.office.cell_at(x, y))
        self.robot.drive(*self._cmd)

    def _watch_moves(self, x: float, y: float, theta: float) -> None:
        """Tell the walkers where moves begin (cell centres) and when the robot drives off."""
        cell = self.office.cell_at(x, y)
        cx, cy = self.office.cell_center(cell)
        near = math.hypot(x - cx, y - cy)
        if near < ARRIVE_RADIUS:
            self.walkers.robot_arrives(cell)
        if self._cmd[0] > 0.0 and cell == self.walkers.attempt_cell and near < DRIVE_OFF_RADIUS:
            # Driving off means moving forward *past* the centre: the approach that ends a move
            # comes from behind it and must not count as the next move.
            quarter = round(theta / (math.pi / 2.0)) % 4
            ax, ay = ((1, 0), (0, 1), (-1, 0), (0, -1))[quarter]
            if (x - cx) * ax + (y - cy) * ay > DRIVE_OFF_PAST:
                self.walkers.robot_drives(theta)

    def advance(self) -> Frame:
        """Run one control period and return what the sensors saw."""
        st = self.settings
        self.robot.update_motors(1.0 / st.control_hz)
        self.session.step(self._steps_per_period)
        self.steps += self._steps_per_period
        self._period += 1
        t = self.time
        x, y, theta = self.robot.truth()
        self._watch_moves(x, y, theta)
        if self._period % 2 == 0 or self.walkers.blocked_areas:
            self.walkers.update(t, (x, y))  # people move slowly: 10 Hz is plenty
            self._place_walkers()
        dx, dy, dth, cov = self.robot.odom()
        odom = Odom(stamp=t, dx=dx, dy=dy, dtheta=dth, dt=1.0 / st.control_hz, covariance=cov)
        scan = truth = clock = walkers = scan_ranges = None
        if self._period % (st.control_hz // st.scan_hz) == 0:
            ranges = np.round(self.robot.scan(), 3)
            scan_ranges = ranges.astype(np.float32)
            lidar = self.robot.lidar
            scan = Scan(stamp=t, angle_min=lidar.angle_min, angle_increment=lidar.angle_increment,
                        range_max=st.robot.lidar_range_max, range_min=st.robot.lidar_range_min,
                        ranges=tuple(ranges.tolist()))
        if self._period % (st.control_hz // st.truth_hz) == 0:
            truth = Truth(stamp=t, x=x, y=y, theta=theta)
            clock = Clock(stamp=t, step=self.steps)
        if self._period % (st.control_hz // st.walkers_hz) == 0:
            walkers = self.walkers_message(t)
        return Frame(odom=odom, scan=scan, truth=truth, clock=clock, walkers=walkers,
                     scan_ranges=scan_ranges)

    def walkers_message(self, t: float) -> Walkers:
        """The visible walkers and blocked areas now."""
        vis = np.flatnonzero(self.walkers.visible)
        return Walkers(
            stamp=t,
            positions=tuple((float(self.walkers.positions[i, 0]),
                             float(self.walkers.positions[i, 1])) for i in vis),
            areas=tuple(self.walkers.areas[i] for i in vis),
            blocked=self.walkers.blocked_areas,
        )

    def truth_cell(self) -> Cell:
        """The grid cell the robot truly is in (evaluation and tests only)."""
        x, y, _ = self.robot.truth()
        return self.office.cell_at(x, y)

    def _place_walkers(self) -> None:
        z = self.settings.walkers.height / 2.0
        placed = np.column_stack([self.walkers.positions,
                                  np.where(self.walkers.visible, z, HIDDEN_Z)])
        moved = np.flatnonzero(np.any(np.abs(placed - self._placed) > 1e-6, axis=1))
        for i in moved:
            self.session.move_kinematic(self._walker_bodies[i], float(placed[i, 0]),
                                        float(placed[i, 1]), float(placed[i, 2]))
        self._placed = placed

