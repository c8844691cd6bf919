"""The simulator node's lock-step: the answer to period k's odometry drives period k + lag + 1."""

from __future__ import annotations

import asyncio
from types import SimpleNamespace

import pytest

from bus.keys import Keys
from bus.memory import MemoryHub, MemoryTransport
from bus.messages import COMMAND_LAG_PERIODS, CmdVel, Odom
from sim_world.sim_node import SimNodeSettings, run_sim_node

KEYS = Keys("lag")


class _FakeWorld:
    """Periods of 50 ms; records which command follows which period."""

    def __init__(self) -> None:
        self.k = 0
        self.time = 0.0
        self.applied: dict[int, float] = {}

    def advance(self) -> SimpleNamespace:
        self.k += 1
        self.time = self.k * 0.05
        odom = Odom(stamp=self.time, dx=0.0, dy=0.0, dtheta=0.0, dt=0.05)
        return SimpleNamespace(odom=odom, scan=None, truth=None, clock=None, walkers=None)

    def command(self, v: float, omega: float) -> None:
        self.applied[self.k] = v  # drives period k + 1


async def _run(lag: int) -> _FakeWorld:
    world = _FakeWorld()
    hub = MemoryHub()
    async with MemoryTransport(hub) as sim_bus, MemoryTransport(hub) as ctl_bus:
        odoms = ctl_bus.subscribe(KEYS.odom, expected=Odom, maxsize=64)

        async def controller() -> None:  # answers each odometry with v = its stamp
            async for _key, msg in odoms:
                assert isinstance(msg, Odom)
                await ctl_bus.publish(KEYS.cmd_vel, CmdVel(stamp=msg.stamp, v=msg.stamp,
                                                           omega=0.0))

        ctl = asyncio.create_task(controller())
        stats = await run_sim_node(sim_bus, KEYS, world,  # type: ignore[arg-type]
                                   SimNodeSettings(max_sim_time=2.0, lag=lag,
                                                   command_timeout=10.0))
        ctl.cancel()
        await asyncio.gather(ctl, return_exceptions=True)
    assert stats.periods == 40 and stats.answer_timeouts == 0
    return world


@pytest.mark.parametrize("lag", [0, 1, 2, 3])
def test_each_period_is_driven_by_the_answer_lag_periods_old(lag: int) -> None:
    world = asyncio.run(asyncio.wait_for(_run(lag), 20.0))
    # Once lock-step has engaged (the first answer arrived), every period's command is fixed.
    for k in range(10, 41):
        assert world.applied[k] == (k - lag) * 0.05, k


def test_the_default_lag_is_the_bus_protocols() -> None:
    assert SimNodeSettings().lag == COMMAND_LAG_PERIODS


def test_a_negative_lag_is_rejected() -> None:
    world = _FakeWorld()

    async def scenario() -> None:
        async with MemoryTransport(MemoryHub()) as bus:
            await run_sim_node(bus, KEYS, world, SimNodeSettings(lag=-1))  # type: ignore[arg-type]

    with pytest.raises(ValueError, match="lag must be at least 0"):
        asyncio.run(asyncio.wait_for(scenario(), 5.0))
