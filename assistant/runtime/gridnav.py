"""Navigation legs in the fast grid simulator (``run --sim grid``): no physics, same policies.

For long scripted runs (a thousand deliveries) and for tests of the dialog side, the runtime
can drive its legs in the grid simulator instead of the pybullet world: the same learned
policies (value iteration on the knowledge base's task MDP), the same truth dynamics from the
map, the same `NavResult`s; ``nav/result`` and ``pose`` (cell centres, zero covariance) are
still published so a monitor shows the run.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Mapping

import numpy as np

from assistant.runtime.navigation import Progress, SimWatch
from bus.keys import Keys
from bus.messages import NavResult, NavStatus, Pose
from bus.protocols import Transport
from nav.outcomes import ACTIONS, GridGeometry
from sim_world.grid_sim import GridSimulator
from sim_world.map_model import OfficeMap

PolicyFor = Callable[[tuple[int, int], Mapping[str, str]], np.ndarray]


class GridLegs:
    """Drives delivery legs in a `GridSimulator` from wherever the robot is."""

    def __init__(self, office: OfficeMap, policy_for: PolicyFor, bus: Transport, keys: Keys,
                 rng: np.random.Generator, clock: Callable[[], float],
                 max_steps: int = 400) -> None:
        self.office = office
        self.policy_for = policy_for
        self.bus = bus
        self.keys = keys
        self.clock = clock
        self.sim = SimWatch()
        self.sim.set(True)  # the grid simulator lives in this process: it cannot die
        self.geometry = GridGeometry.from_free(np.asarray(office.free, dtype=bool))
        self.world = GridSimulator(office, None, rng, max_steps=max_steps)
        self.cell = office.shop.anchor
        self._ids = itertools.count(1)

    async def start(self) -> None:
        """Nothing to subscribe to."""

    async def close(self) -> None:
        """Nothing to release."""

    async def resume(self, timeout_s: float | None = None) -> bool:
        """Always available."""
        return True

    async def navigate(self, task_id: str, goal: str, stamp: float = 0.0,
                       factors: Mapping[str, str] | None = None,
                       timeout_s: float = 600.0, progress: Progress | None = None
                       ) -> NavResult:
        """One leg from the current cell to the region `goal`, move by move."""
        leg_id = f"{task_id}/leg{next(self._ids)}"
        target = self.office.region(goal).anchor
        policy = self.policy_for(target, dict(factors or {}))
        cell = self.world.reset(self.cell, target)
        steps, done, status = 0, cell == target, NavStatus.SUCCEEDED
        while not done:
            step = self.world.step(ACTIONS[int(policy[self.geometry.state(cell)])])
            cell, steps = step.cell, steps + 1
            if step.terminated:
                done = True
                status = NavStatus.SUCCEEDED if cell == target else NavStatus.FAILED
            elif step.truncated:
                done, status = True, NavStatus.TRUNCATED
        success = status is NavStatus.SUCCEEDED
        # A robot trapped by walkers or out of steps is brought back to the shop by a person.
        self.cell = cell if success else self.office.shop.anchor
        message = "" if success else ("trapped by walkers" if status is NavStatus.FAILED
                                      else "step budget used up")
        x, y = self.office.cell_center(cell)
        await self.bus.publish(self.keys.pose, Pose(stamp=self.clock(), x=x, y=y, theta=0.0,
                                                    cell=cell))
        result = NavResult(stamp=self.clock(), task_id=leg_id, success=success, steps=steps,
                           cost=float(steps), status=status, message=message, cell=cell)
        await self.bus.publish(self.keys.nav_result, result)
        return result
