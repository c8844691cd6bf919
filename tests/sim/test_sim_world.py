"""The pybullet office built from the map: walls, lidar, odometry, resets, walkers, bad input."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from bus.errors import MapError
from bus.messages import Move, NavGoal, NavResult, NavStatus
from nav.navigator import NavStack, PhysicalNavEnvironment
from sim_world.office_map import load_map, parse_map
from sim_world.robot import RobotSpec
from sim_world.world import OfficeWorld, WorldSettings, wall_box_arrays

pytestmark = pytest.mark.sim


@pytest.fixture(scope="module")
def office():  # type: ignore[no-untyped-def]
    return load_map()


def _beam(scan_ranges: tuple[float, ...], angle: float) -> float:
    n = len(scan_ranges)
    i = round((angle + math.pi) / (2 * math.pi / n)) % n
    return scan_ranges[i]


def _first_scan(world: OfficeWorld):  # type: ignore[no-untyped-def]
    for _ in range(4):
        frame = world.advance()
        if frame.scan is not None:
            return frame.scan
    raise AssertionError("no scan in four periods")


def test_walls_are_few_merged_boxes(office) -> None:  # type: ignore[no-untyped-def]
    centres, half = wall_box_arrays(office, 1.0)
    wall_cells = int((~office.free).sum())
    assert len(centres) < wall_cells / 10
    # The boxes cover exactly the wall cells (plus the ring outside the grid).
    area = float((4 * half[:, 0] * half[:, 1]).sum())
    s = office.cell_size
    ring = 2 * (office.width + 2) + 2 * office.height
    assert area == pytest.approx((wall_cells + ring) * s * s)


def test_lidar_sees_walls_at_map_distances_and_never_itself(office) -> None:  # type: ignore[no-untyped-def]
    with OfficeWorld(office, np.random.default_rng(0)) as world:
        scan = _first_scan(world)
        x, y, th = world.robot.truth()
        assert (x, y) == pytest.approx(office.cell_center(office.shop.anchor), abs=0.01)
        assert abs(th) < 0.01
        assert len(scan.ranges) == 360
        assert scan.angle_increment == pytest.approx(2 * math.pi / 360)
        # Shop anchor (8, 8): the wall column x=10 starts at 5.0 m, the west wall ends at 0.5 m,
        # the door above leads to the core wall starting at y=6.5 m.
        assert _beam(scan.ranges, 0.0) == pytest.approx(5.0 - x, abs=0.05)
        assert _beam(scan.ranges, math.pi) == pytest.approx(x - 0.5, abs=0.05)
        assert _beam(scan.ranges, math.pi / 2) == pytest.approx(6.5 - y, abs=0.05)
        ranges = np.array(scan.ranges)
        assert ranges.min() > RobotSpec().radius  # the robot never sees its own body
        assert ranges.max() <= scan.range_max


def test_dropout_reports_range_max(office) -> None:  # type: ignore[no-untyped-def]
    settings = WorldSettings(robot=RobotSpec(lidar_dropout=0.5))
    with OfficeWorld(office, np.random.default_rng(1), settings=settings) as world:
        ranges = np.array(_first_scan(world).ranges)
    dropped = np.mean(ranges == settings.robot.lidar_range_max)
    assert 0.35 < dropped < 0.65


def test_driving_odometry_follows_truth(office) -> None:  # type: ignore[no-untyped-def]
    with OfficeWorld(office, np.random.default_rng(2), start=(3, 4)) as world:
        x = y = th = 0.0
        x0, y0, th0 = world.robot.truth()
        x, y, th = x0, y0, th0
        for v, w, n in ((0.4, 0.0, 40), (0.0, 1.0, 30), (0.3, 0.3, 30)):
            world.command(v, w)
            for _ in range(n):
                o = world.advance().odom
                c, s = math.cos(th), math.sin(th)
                x, y, th = x + c * o.dx - s * o.dy, y + s * o.dx + c * o.dy, th + o.dtheta
        tx, ty, tth = world.robot.truth()
        assert math.hypot(tx - x0, ty - y0) > 0.7  # it really drove
        assert math.hypot(tx - x, ty - y) < 0.05
        assert abs(math.atan2(math.sin(tth - th), math.cos(tth - th))) < 0.03


def test_a_robot_at_rest_stays_put(office) -> None:  # type: ignore[no-untyped-def]
    # The wheels are held when the base is at rest (`sim_world.robot`'s brake): zero-velocity
    # motors alone let the base creep, and the runtime idles for long spells while it practises
    with OfficeWorld(office, np.random.default_rng(1)) as world:
        world.command(0.3, 0.0)
        for _ in range(20):
            world.advance()
        world.command(0.0, 0.0)
        for _ in range(40):  # ramp down to rest
            world.advance()
        x0, y0, th0 = world.robot.truth()
        for _ in range(20_000):  # 1,000 simulated seconds
            world.advance()
        x, y, th = world.robot.truth()
        assert math.hypot(x - x0, y - y0) < 0.005
        assert abs(th - th0) < 0.01


def test_the_first_leg_after_a_long_idle_leaves_the_shop(office) -> None:  # type: ignore[no-untyped-def]
    # The robot waits at the shop with its navigation stack localising all along (as while the
    # runtime practises), then its first leg leaves by the shop door: a base that crept while
    # it waited would clip the door's jamb and have every move of the leg reported blocked.
    regions = office.anchors()
    with OfficeWorld(office, np.random.default_rng(0)) as world:
        stack = NavStack(office.free, office.cell_size, office.shop.anchor, regions)

        def period() -> list[NavResult]:
            frame = world.advance()
            if frame.scan is not None:
                stack.on_scan(frame.scan)
            out = stack.on_odom(frame.odom)
            world.command(out.v, out.omega)
            return out.results

        hz = world.settings.control_hz
        for _ in range(1_000 * hz):  # 1,000 simulated seconds idle
            assert not period()
        stack.submit(NavGoal(stamp=world.time, task_id="first", goal="room2", max_steps=60))
        results: list[NavResult] = []
        for _ in range(300 * hz):  # 60 moves take far less; the budget ends a wedged leg first
            results = period()
            if results:
                break
        assert len(results) == 1, "the leg neither arrived nor used up its step budget"
        (res,) = results
        assert (res.status, res.message) == (NavStatus.SUCCEEDED, "")
        assert res.success and res.steps <= 60
        assert world.truth_cell() == office.region("room2").anchor


def test_reset_moves_bodies_without_reloading(office) -> None:  # type: ignore[no-untyped-def]
    with OfficeWorld(office, np.random.default_rng(3)) as world:
        bodies = world.session.body_count()
        for cell in ((3, 4), (15, 11), office.rooms["room2"].anchor, office.shop.anchor):
            world.reset(cell, 1.0)
            world.advance()
            assert world.truth_cell() == cell
        assert world.session.body_count() == bodies
        with pytest.raises(MapError, match="not a free cell"):
            world.reset((0, 0))


def _blocked_share(office, br: float, n: int) -> float:  # type: ignore[no-untyped-def]
    office = office.with_blocking_rate(br)
    area = office.blocking_area("ba4")
    start = (8, 11)
    assert start in area.cells and office.is_free((9, 11))
    with OfficeWorld(office, np.random.default_rng(4)) as world:
        env = PhysicalNavEnvironment(world, NavStack(office.free, office.cell_size, start))
        blocked = []
        for _ in range(n):
            env.reset(start, (0, 0))
            step = env.step(Move.RIGHT)
            blocked.append(step.report.blocked)
            assert step.cell == ((8, 11) if step.report.blocked else (9, 11))
            assert step.cell == world.truth_cell()
            assert step.outcome == ("stay" if step.report.blocked else "intended")
    return float(np.mean(blocked))


def test_walkers_block_at_rate_one_and_never_at_rate_zero(office) -> None:  # type: ignore[no-untyped-def]
    assert _blocked_share(office, 1.0, 3) == 1.0
    assert _blocked_share(office, 0.0, 3) == 0.0


def test_bad_map_input(office) -> None:  # type: ignore[no-untyped-def]
    tiny = dataclasses.replace(office, cell_size=0.3)
    with pytest.raises(MapError, match="too small for a robot"):
        OfficeWorld(tiny, np.random.default_rng(0))
    with pytest.raises(MapError, match="cell_size"):
        parse_map({"width": 5, "height": 5, "cell_size": -1, "shop": {}, "rooms": {},
                   "dynamics": {}})
    with pytest.raises(ValueError, match="must divide control_hz"):
        WorldSettings(scan_hz=3)


def test_same_seed_replays_exactly(office) -> None:  # type: ignore[no-untyped-def]
    def run() -> list[tuple[float, ...]]:
        out = []
        with OfficeWorld(office, np.random.default_rng(9)) as world:
            for k in range(60):
                world.command(0.3 if k % 20 < 12 else 0.0, 0.8 if k % 20 >= 12 else 0.1)
                frame = world.advance()
                out.append((*world.robot.truth(), frame.odom.dx, frame.odom.dtheta,
                            *(frame.scan.ranges[:5] if frame.scan else ())))
        return out

    assert run() == run()
