"""Navigation on the physical robot: localise, run a learned MDP policy move by move, report.

`NavStack` is the whole navigation side of one robot as plain synchronous code: the EKF
`Localizer`, the `MoveExecutor` and the task-level `Navigator`, fed by `Odom`/`Scan` messages and
answering each odometry period with a drive command. Two drivers run it:

* `nav.node.run_nav_node` on a bus `Transport` (memory or zenoh), driving a robot through a
  `nav.protocols.RobotLink` (our simulator's keys, or a ROS 2 robot's topics), with the
  command lag of that robot compensated (`nav.controller.CommandPredictor`).
* `PhysicalNavEnvironment` in-process on a `Plant`: a `nav.protocols.NavEnvironment`, so R-Max
  learns from physical moves exactly as from the grid simulator (no delay: each command drives
  the very next period).

The map arrives as plain data (free mask, cell size, region anchors); nav never reads map files.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import numpy as np

from bus.messages import (
    Move,
    MoveResult,
    NavGoal,
    NavResult,
    NavStatus,
    Odom,
    Pose,
    Scan,
)
from nav.controller import BaseLimits, CommandPredictor
from nav.ekf import Localizer
from nav.executor import ExecutorSettings, MoveExecutor, MoveReport, Plant
from nav.landmarks import MapField, ScanMatcher
from nav.mdp import GridMDP, value_iteration
from nav.outcomes import ACTIONS, N_OUTCOMES, Cell, GridGeometry, Outcome

PolicyProvider = Callable[[Cell, Mapping[str, str]], np.ndarray]
"""(goal cell, factor values) -> policy: an action index per MDP state."""


def shortest_path_policies(geometry: GridGeometry) -> PolicyProvider:
    """A provider planning on a model where every move goes as intended (no knowledge yet)."""
    probs = np.zeros((geometry.n_cells, N_OUTCOMES))
    probs[:, Outcome.INTENDED.code] = 1.0
    base = GridMDP.from_outcomes(geometry, probs)
    cache: dict[Cell, np.ndarray] = {}

    def provide(goal: Cell, _factors: Mapping[str, str]) -> np.ndarray:
        if goal not in cache:
            cache[goal] = value_iteration(base.with_goal(goal), gamma=0.99, tol=1e-3)[1]
        return cache[goal]

    return provide


@dataclass(slots=True)
class _Task:
    goal: NavGoal
    cell: Cell
    policy: np.ndarray
    steps: int = 0


class Navigator:
    """Runs navigation tasks: one policy move at a time until the goal or the step budget."""

    def __init__(self, geometry: GridGeometry, policy_for: PolicyProvider,
                 regions: Mapping[str, Cell], step_cost: float = 1.0) -> None:
        self.geometry = geometry
        self.policy_for = policy_for
        self.regions = dict(regions)
        self.step_cost = step_cost
        self.task: _Task | None = None

    def goal_cell(self, goal: NavGoal) -> Cell | None:
        """The target cell of a goal, None when it names nothing known."""
        if goal.cell is not None:
            c = (int(goal.cell[0]), int(goal.cell[1]))
        elif goal.goal in self.regions:
            c = self.regions[goal.goal]
        else:
            return None
        h, w = self.geometry.free.shape
        return c if (0 <= c[0] < w and 0 <= c[1] < h and self.geometry.free[c[1], c[0]]) else None

    def start(self, goal: NavGoal, cell: Cell, stamp: float) -> Move | NavResult:
        """Begin a task from `cell`: the first move, or the result if there is nothing to do."""
        target = self.goal_cell(goal)
        if target is None:
            return NavResult(stamp=stamp, task_id=goal.task_id, success=False, steps=0, cost=0.0,
                             status=NavStatus.FAILED, cell=cell,
                             message=f"unknown or blocked goal {goal.goal or goal.cell!r}")
        policy = self.policy_for(target, goal.factors)
        self.task = _Task(goal=goal, cell=target, policy=policy)
        return self._next(cell, stamp)

    def on_report(self, report: MoveReport, stamp: float) -> Move | NavResult:
        """Account one finished move: the next move, or the task's result."""
        if self.task is None:
            raise RuntimeError("no navigation task in progress")
        self.task.steps += 1
        return self._next(report.end, stamp)

    def cancel(self, stamp: float, cell: Cell, status: NavStatus = NavStatus.CANCELLED,
               message: str = "") -> NavResult | None:
        """End the current task early (None if there is none)."""
        task, self.task = self.task, None
        if task is None:
            return None
        return NavResult(stamp=stamp, task_id=task.goal.task_id, success=False, steps=task.steps,
                         cost=task.steps * self.step_cost, status=status, message=message,
                         cell=cell)

    def _next(self, cell: Cell, stamp: float) -> Move | NavResult:
        task = self.task
        if task is None:
            raise RuntimeError("no navigation task in progress")
        done = cell == task.cell
        if done or task.steps >= task.goal.max_steps:
            self.task = None
            status = NavStatus.SUCCEEDED if done else NavStatus.TRUNCATED
            return NavResult(stamp=stamp, task_id=task.goal.task_id, success=done,
                             steps=task.steps, cost=task.steps * self.step_cost, status=status,
                             cell=cell, message="" if done else "step budget used up")
        try:
            state = self.geometry.state(cell)
        except ValueError:
            return self.cancel(stamp, cell, NavStatus.INTERRUPTED,
                               f"localised outside the free cells at {cell}") or NavResult(
                stamp=stamp, task_id="", success=False, steps=0, cost=0.0,
                status=NavStatus.INTERRUPTED)
        return ACTIONS[int(task.policy[state])]


@dataclass(slots=True)
class StackOutput:
    """What one odometry period produced on the navigation side."""

    v: float
    omega: float
    pose: Pose
    moves: list[MoveResult] = field(default_factory=list)
    results: list[NavResult] = field(default_factory=list)


class NavStack:
    """Localiser + executor + navigator of one robot, fed message by message.

    Args:
        free: bool ``[height, width]``, True = traversable (plain data from the map).
        cell_size: Metres per cell.
        start: The cell the robot starts in (facing +x); localisation starts there.
        regions: Region name -> anchor cell, for goals given by name.
        policy_for: Policy provider (default: shortest paths).
        dt: Control period, seconds.
        executor: Obstacle detection and limits.
        command_delay: Periods between the odometry a command answers and the period it
            first drives, minus one (0: the next period, as in-process; `run_nav_node` sets
            the bus's `COMMAND_LAG_PERIODS`). Moves are controlled on the pose predicted
            that far ahead (`nav.controller.CommandPredictor`).
        base: The base's acceleration limits, for that prediction.
    """

    def __init__(self, free: np.ndarray, cell_size: float, start: Cell,
                 regions: Mapping[str, Cell] | None = None,
                 policy_for: PolicyProvider | None = None, dt: float = 0.05,
                 executor: ExecutorSettings | None = None, command_delay: int = 0,
                 base: BaseLimits | None = None) -> None:
        self.cell_size = cell_size
        self.geometry = GridGeometry.from_free(np.asarray(free, dtype=bool))
        self.matcher = ScanMatcher(MapField(~self.geometry.free, cell_size))
        x, y = (start[0] + 0.5) * cell_size, (start[1] + 0.5) * cell_size
        self.localizer = Localizer(self.matcher, x, y, 0.0)
        self.executor = MoveExecutor(self.geometry, cell_size, self.matcher, executor, dt=dt)
        self.navigator = Navigator(self.geometry, policy_for or shortest_path_policies(
            self.geometry), regions or {})
        self.predictor = CommandPredictor(command_delay, dt, base)
        self._scans: deque[Scan] = deque(maxlen=8)
        self._goals: list[NavGoal] = []
        self._task_id = ""
        self.last_report: MoveReport | None = None

    def reset_pose(self, cell: Cell, theta: float = 0.0) -> None:
        """Relocalise at a known cell centre (the start of an episode)."""
        x, y = (cell[0] + 0.5) * self.cell_size, (cell[1] + 0.5) * self.cell_size
        self.localizer.reset(x, y, theta)
        self.predictor.reset()

    def set_command_delay(self, periods: int) -> None:
        """Compensate `periods` commands in flight from now on (see `CommandPredictor`)."""
        self.predictor = CommandPredictor(periods, self.predictor.dt, self.predictor.limits)

    @property
    def cell(self) -> Cell:
        """The cell of the current estimate."""
        x, y, _ = self.localizer.ekf.mean
        return self._cell_of(x, y)

    def _cell_of(self, x: float, y: float) -> Cell:
        return (math.floor(x / self.cell_size), math.floor(y / self.cell_size))

    def submit(self, goal: NavGoal) -> None:
        """Queue a navigation task (started at the next period when idle)."""
        self._goals.append(goal)

    def move(self, move: Move, t: float) -> None:
        """Start one stand-alone move now (no task)."""
        self.executor.begin(move, self.cell, t)

    def on_scan(self, scan: Scan) -> None:
        """Keep a sweep for the odometry period it belongs to (which localises with it)."""
        self._scans.append(scan)

    def on_odom(self, odom: Odom) -> StackOutput:
        """Predict, fuse a pending sweep, step the executor and the navigator."""
        t = odom.stamp
        self.localizer.on_odom(odom)
        scan = None
        # The newest sweep up to this period's end; sweeps of later periods (taken early from
        # a queue holding several periods) wait for their own odometry.
        while self._scans and self._scans[0].stamp <= t + 1e-9:
            scan = self._scans.popleft()
        if scan is not None:
            self.localizer.on_scan(scan)
        mean = self.localizer.ekf.mean
        if scan is not None and self.executor.busy:
            self.executor.observe_scan(scan, mean)
        out = StackOutput(v=0.0, omega=0.0, pose=self.localizer.pose(t, self.cell_size))
        rate = 1.0 / odom.dt if odom.dt > 0 else 0.0
        ahead = self.predictor.predict(mean, odom.dx * rate, odom.dtheta * rate)
        cell = self._cell_of(float(ahead[0]), float(ahead[1]))
        if not self.executor.busy and self.navigator.task is None and self._goals:
            goal = self._goals.pop(0)
            self._task_id = goal.task_id
            self._dispatch(self.navigator.start(goal, cell, t), t, out, cell)
        v, w, report = self.executor.tick(t, ahead)
        if report is not None:
            self.last_report = report
            out.moves.append(MoveResult(
                stamp=t, task_id=self._task_id if self.navigator.task else "", move=report.move,
                start=report.start, end=report.end, outcome=report.outcome.value,
                blocked=report.blocked, duration=report.duration))
            if self.navigator.task is not None:
                self._dispatch(self.navigator.on_report(report, t), t, out, report.end)
                v, w, _ = self.executor.tick(t, ahead)
        out.v, out.omega = v, w
        self.predictor.sent(v, w)
        return out

    def _dispatch(self, nxt: Move | NavResult, t: float, out: StackOutput, cell: Cell) -> None:
        if isinstance(nxt, NavResult):
            out.results.append(nxt)
        else:
            self.executor.begin(nxt, cell, t)


@dataclass(frozen=True, slots=True)
class PhysicalStep:
    """One physically executed move as a `nav.protocols.NavStep`."""

    cell: Cell
    reward: float
    terminated: bool
    truncated: bool
    outcome: str | None
    report: MoveReport


class PhysicalNavEnvironment:
    """A `nav.protocols.NavEnvironment` whose moves are driven on a `Plant` (the pybullet world).

    Episodes start by putting the robot at rest in the start cell (the plant moves bodies) and
    relocalising there; each `step` runs control periods until the executor reports the move.
    Rewards follow the grid simulator: ``-step_cost`` per move, ``+rmax`` on reaching the goal.
    """

    def __init__(self, plant: Plant, stack: NavStack, step_cost: float = 1.0,
                 rmax: float = 100.0, max_periods: int = 2000) -> None:
        self.plant = plant
        self.stack = stack
        self.step_cost = step_cost
        self.rmax = rmax
        self.max_periods = max_periods
        self._goal: Cell = (0, 0)
        self._t = 0.0

    def reset(self, start: Cell, goal: Cell) -> Cell:
        """Put the robot in `start` (facing +x) for an episode towards `goal`."""
        self.plant.reset(start, 0.0)
        self.plant.command(0.0, 0.0)
        self.stack.reset_pose(start, 0.0)
        self._goal = goal
        return start

    def step(self, move: Move) -> PhysicalStep:
        """Drive one move to its end and report it."""
        self.stack.move(move, self._t)
        for _ in range(self.max_periods):
            frame = self.plant.advance()
            if frame.scan is not None:
                self.stack.on_scan(frame.scan)
            out = self.stack.on_odom(frame.odom)
            self._t = frame.odom.stamp
            self.plant.command(out.v, out.omega)
            if out.moves:
                rep = self.stack.last_report
                if rep is None:  # pragma: no cover - on_odom always records it
                    break
                done = rep.end == self._goal
                return PhysicalStep(cell=rep.end, reward=-self.step_cost + (self.rmax if done
                                                                            else 0.0),
                                    terminated=done, truncated=False, outcome=rep.outcome.value,
                                    report=rep)
        raise RuntimeError(f"move {move.value} did not end within {self.max_periods} periods")
