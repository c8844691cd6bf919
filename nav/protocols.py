"""What navigation consumes in-process: a grid environment (one episode or a batch), a robot.

R-Max (`nav.rmax`) learns against these protocols and never imports a simulator: the fast grid
simulator (`sim_world.grid_sim`), the pybullet world behind the move executor, or a fake in a
test all fit. Conventions (docs/architecture.md, "Conventions"): cells are ``(x, y)``, x right,
y up, 0-based; a move is `bus.messages.Move` (UP is +y); `outcome` is a `nav.outcomes.Outcome`
value string (``"intended"``, ``"veer_left"``, ``"veer_right"``, ``"stay"``, ``"trapped"``) or
None when the environment only knows the cell it ended in (the learner then classifies the
move by geometry). Rewards follow the task: a small cost per move, ``+Rmax`` on reaching the
goal, ``-Rmax`` when trapped or cut off.

`terminated` means the episode ended in the task's own terms (goal reached or trapped);
`truncated` means it was cut off (step limit, interruption). A learner must not treat a
truncated step as entering a terminal state (Gymnasium's distinction).
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

from bus.messages import CmdVel, Move, Odom, Scan

Cell = tuple[int, int]


@runtime_checkable
class NavStep(Protocol):
    """The result of one move (e.g. `sim_world.grid_sim.GridStep`)."""

    @property
    def cell(self) -> Cell:
        """Cell the robot is in after the move."""
        ...

    @property
    def reward(self) -> float:
        """Reward of the move (cost, goal bonus, failure or cut-off penalty)."""
        ...

    @property
    def terminated(self) -> bool:
        """The goal was reached or the robot was trapped."""
        ...

    @property
    def truncated(self) -> bool:
        """The episode was cut off (not a terminal state)."""
        ...

    @property
    def outcome(self) -> str | None:
        """The move's `nav.outcomes.Outcome` value, or None if unknown."""
        ...


@runtime_checkable
class NavEnvironment(Protocol):
    """One navigation episode at a time."""

    def reset(self, start: Cell, goal: Cell) -> Cell:
        """Start an episode from `start` towards `goal`; returns the start cell."""
        ...

    def step(self, move: Move) -> NavStep:
        """Execute one move."""
        ...


@runtime_checkable
class BatchNavStep(Protocol):
    """One move in each of N parallel episodes (arrays of length N)."""

    @property
    def cells(self) -> np.ndarray:
        """Cells (x, y) after the move, int [N, 2]."""
        ...

    @property
    def reward(self) -> np.ndarray:
        """Rewards, float [N]; 0 for episodes that had already ended."""
        ...

    @property
    def terminated(self) -> np.ndarray:
        """Whether this move reached the goal or trapped the robot, bool [N]."""
        ...

    @property
    def truncated(self) -> np.ndarray:
        """Whether this move hit the step limit, bool [N]."""
        ...

    @property
    def outcome(self) -> np.ndarray:
        """Outcome codes (`nav.outcomes.Outcome.code`), int8 [N]; -1 where the episode had ended."""
        ...


@runtime_checkable
class BatchNavEnvironment(Protocol):
    """N parallel, independent episodes of one navigation task (vectorised)."""

    def reset_batch(self, start: Cell, goal: Cell, n: int) -> np.ndarray:
        """Start N episodes; returns int [N, 2] start cells."""
        ...

    def step_batch(self, actions: np.ndarray) -> BatchNavStep:
        """One move per episode (int [N] action indices of `nav.outcomes.ACTIONS`).

        Episodes that have ended ignore their action.
        """
        ...


@runtime_checkable
class RobotLink(Protocol):
    """Where the navigation node's sensing comes from and its drive commands go.

    `nav.node.run_nav_node` serves one: our simulator's bus keys by default
    (`nav.node.BusRobotLink`: ``sim/odom``, ``sim/scan``, ``cmd_vel``), a ROS 2 robot's
    topics in ``run --ros2``. Odometry is our increment (`bus.messages.Odom`) whatever the
    robot speaks; sweeps and increments carry stamps of one clock.
    """

    async def odom(self) -> Odom:
        """The next odometry increment (EOFError once the link is closed)."""
        ...

    def scans(self) -> list[Scan]:
        """The sweeps that have arrived, oldest first, without waiting."""
        ...

    async def command(self, cmd: CmdVel) -> None:
        """Send one drive command (stamped with the odometry it answers)."""
        ...

    async def close(self) -> None:
        """Stop receiving (idempotent)."""
        ...
