"""Conformance suite every bus transport passes: in-memory and real zenoh on loopback.

Each test runs its scenario in a fresh event loop with an overall timeout; every await on the
bus has its own timeout. Zenoh buses use their own free port with multicast scouting off.
"""

from __future__ import annotations

import asyncio
import json
import os
import signal
import subprocess
import sys
from collections.abc import AsyncIterator, Awaitable, Callable, Coroutine
from contextlib import AsyncExitStack, asynccontextmanager
from pathlib import Path
from typing import Any

import pytest

from bus.config import ZenohConfig
from bus.errors import BadInputError, PayloadError
from bus.keys import Keys
from bus.memory import MemoryHub, MemoryTransport
from bus.messages import Belief, DeliveryRequest, Pose, Request, RequestProbability, Scan
from bus.protocols import BadPayload, LivelinessEvent, Transport
from bus.zenoh_transport import ZenohTransport
from tests.fixtures.net import free_port

T = 5.0  # seconds: bound on any single wait
KEYS = Keys()
ROOT = Path(__file__).resolve().parents[2]


def pose(t: float, x: float = 1.0) -> Pose:
    return Pose(stamp=t, x=x, y=2.0, theta=0.25, cell=(0, 1), covariance=(0.01,) * 9)


Opener = Callable[[], Awaitable[Transport]]


class Bus:
    """Opens transports that all share one bus (one hub or one zenoh port)."""

    def __init__(self, kind: str) -> None:
        self.kind = kind
        self.port = free_port()
        self.hub: MemoryHub | None = None

    async def open(self) -> Transport:
        if self.kind == "memory":
            if self.hub is None:
                self.hub = MemoryHub()
            return MemoryTransport(self.hub)
        return await ZenohTransport.open(ZenohConfig.loopback(self.port))


@pytest.fixture(params=["memory", "zenoh"])
def bus(request: pytest.FixtureRequest) -> Bus:
    return Bus(request.param)


def run(coro: Coroutine[Any, Any, None], timeout: float = 20.0) -> None:
    asyncio.run(asyncio.wait_for(coro, timeout))


@asynccontextmanager
async def transports(bus: Bus, n: int) -> AsyncIterator[list[Transport]]:
    async with AsyncExitStack() as stack:
        out = []
        for _ in range(n):
            t = await bus.open()
            stack.push_async_callback(t.close)
            out.append(t)
        yield out


async def ready(pub: Transport, key: str) -> None:
    assert await pub.wait_for_subscribers(key, T), f"no subscriber matched {key}"


def test_publish_subscribe_round_trip(bus: Bus) -> None:
    async def scenario() -> None:
        async with transports(bus, 2) as (a, b):
            sub = b.subscribe(KEYS.pose)
            await ready(a, KEYS.pose)
            for i in range(3):
                await a.publish(KEYS.pose, pose(float(i)))
            got = [await sub.recv(T) for _ in range(3)]
            assert got == [(KEYS.pose, pose(float(i))) for i in range(3)]
            assert sub.dropped == 0

    run(scenario())


def test_raw_subscription_yields_the_bytes_as_sent(bus: Bus) -> None:
    async def scenario() -> None:
        async with transports(bus, 2) as (a, b):
            raw = b.subscribe_raw("krr/robot1/**")
            await ready(a, KEYS.pose)
            await a.publish(KEYS.pose, pose(1.0))
            await a.publish_raw(KEYS.belief, b"not json at all")
            key, payload = await raw.recv(T)
            assert key == KEYS.pose and json.loads(payload)["schema"] == "krr.pose/1"
            assert await raw.recv(T) == (KEYS.belief, b"not json at all")
            await raw.close()
            with pytest.raises(EOFError):
                await raw.recv(T)

    run(scenario())


def test_batched_raw_subscription_keeps_every_sample_in_order(bus: Bus) -> None:
    async def scenario() -> None:
        async with transports(bus, 2) as (a, b):
            raw = b.subscribe_raw("krr/robot1/**", maxsize=1000, batch_s=0.05)
            await ready(a, KEYS.pose)
            for i in range(200):
                await a.publish(KEYS.pose, pose(float(i)))
            got = [await raw.recv(T)]  # woken by the batch's timer (zenoh), at once (memory)
            while len(got) < 200:
                got += raw.take_ready() or [await raw.recv(T)]
            assert [json.loads(p)["stamp"] for _k, p in got] == [float(i) for i in range(200)]
            assert raw.dropped == 0
            await raw.close()
            with pytest.raises(EOFError):
                await raw.recv(T)

    run(scenario())


def test_batched_raw_subscription_drops_oldest_and_counts(bus: Bus) -> None:
    async def scenario() -> None:
        async with transports(bus, 2) as (a, b):
            small = b.subscribe_raw(KEYS.pose, maxsize=2, batch_s=0.05)
            await ready(a, KEYS.pose)
            for i in range(5):
                await a.publish(KEYS.pose, pose(float(i)))
            kept: list[tuple[str, bytes]] = []
            async with asyncio.timeout(T):
                while small.dropped + len(kept) < 5:
                    kept += small.take_ready()
                    await asyncio.sleep(0.2)  # several batches: all five pulled at once
            assert small.dropped + len(kept) == 5
            assert json.loads(kept[-1][1])["stamp"] == 4.0

    run(scenario())


def test_nested_message_crosses_intact(bus: Bus) -> None:
    belief = Belief(
        stamp=3.0, task_id="d1", turn=2, marginals={"item": {"coke": 0.9, "coffee": 0.1}},
        top=(RequestProbability(request=Request(item="coke", room="room2", person="bob"),
                                probability=0.6),),
        entropy=1.2,
    )

    async def scenario() -> None:
        async with transports(bus, 2) as (a, b):
            sub = b.subscribe(KEYS.belief, expected=Belief)
            await ready(a, KEYS.belief)
            await a.publish(KEYS.belief, belief)
            assert await sub.recv(T) == (KEYS.belief, belief)

    run(scenario())


def test_wildcards(bus: Bus) -> None:
    other = Keys("robot2")
    scan = Scan(stamp=0.0, angle_min=-3.14, angle_increment=0.0175, range_max=8.0,
                ranges=(1.0, 8.0, 2.5))

    async def scenario() -> None:
        async with transports(bus, 2) as (a, b):
            any_pose = b.subscribe("krr/*/pose")
            robot1 = b.subscribe(KEYS.everything)
            sim = b.subscribe("krr/robot1/sim/*")
            marker = b.subscribe("marker")
            for key in (KEYS.pose, other.pose, KEYS.scan, "marker"):
                await ready(a, key)
            await a.publish(KEYS.pose, pose(1.0))
            await a.publish(other.pose, pose(2.0))
            await a.publish(KEYS.scan, scan)
            await a.publish(KEYS.request, DeliveryRequest(stamp=0.0, text="marker"))
            await a.publish_raw("marker", b"end")
            await marker.recv(T)
            # Everything published before the marker has been handed over by now.
            assert [k for k, _ in [await any_pose.recv(T), await any_pose.recv(T)]] == [
                KEYS.pose, other.pose]
            assert [(await robot1.recv(T))[0] for _ in range(3)] == [
                KEYS.pose, KEYS.scan, KEYS.request]
            assert await sim.recv(T) == (KEYS.scan, scan)
            for s in (any_pose, robot1, sim):
                with pytest.raises(TimeoutError):
                    await s.recv(0.05)

    run(scenario())


def test_bad_payloads_are_reported_not_fatal(bus: Bus) -> None:
    async def scenario() -> None:
        async with transports(bus, 2) as (a, b):
            sub = b.subscribe(KEYS.request, expected=DeliveryRequest)
            await ready(a, KEYS.request)
            await a.publish_raw(KEYS.request, b"{not json")
            await a.publish(KEYS.request, pose(0.0))  # right JSON, wrong schema for this key
            good = DeliveryRequest(stamp=1.0, text="a coke for bob", request_id="r1")
            await a.publish(KEYS.request, good)
            key, bad = await sub.recv(T)
            assert isinstance(bad, BadPayload) and key == KEYS.request
            assert "not JSON" in bad.error and bad.payload == b"{not json"
            _, wrong = await sub.recv(T)
            assert isinstance(wrong, BadPayload)
            assert "expected schema 'krr.delivery_request/1'" in wrong.error
            assert await sub.recv(T) == (KEYS.request, good)

    run(scenario())


def test_encoding_errors_raise_at_the_sender(bus: Bus) -> None:
    async def scenario() -> None:
        async with transports(bus, 1) as (a,):
            with pytest.raises(PayloadError, match="non-finite"):
                await a.publish(KEYS.pose, pose(0.0, x=float("nan")))
            with pytest.raises(BadInputError, match="wildcards"):
                await a.publish("krr/*/pose", pose(0.0))
            with pytest.raises(BadInputError, match="bad key expression"):
                a.subscribe("krr//pose")

    run(scenario())


def test_bounded_queue_drops_oldest(bus: Bus) -> None:
    async def scenario() -> None:
        async with transports(bus, 2) as (a, b):
            small = b.subscribe(KEYS.pose, maxsize=2)
            await ready(a, KEYS.pose)
            for i in range(5):
                await a.publish(KEYS.pose, pose(float(i)))
            # Wait for all five rather than for a later sample on another key: under load
            # zenoh delivered such a marker before the poses (seen: 0 dropped at the marker,
            # 3 a moment later), so cross-key order is not part of the contract.
            async with asyncio.timeout(T):
                while small.dropped + small.pending() < 5:
                    await asyncio.sleep(0.005)
            assert small.dropped == 3
            assert [(await small.recv(T))[1] for _ in range(2)] == [pose(3.0), pose(4.0)]

    run(scenario())


def test_liveliness_appear_and_disappear(bus: Bus) -> None:
    sim, nav = KEYS.alive("sim"), KEYS.alive("nav")

    async def scenario() -> None:
        async with transports(bus, 2) as (a, b):
            token = await a.declare_token(sim)
            early = b.watch_liveliness(KEYS.alive_all)  # history: sees the token already there
            assert await early.recv(T) == LivelinessEvent(key=sim, alive=True)
            late = b.watch_liveliness(KEYS.alive_all, history=False)
            nav_token = await a.declare_token(nav)
            assert await early.recv(T) == LivelinessEvent(key=nav, alive=True)
            assert await late.recv(T) == LivelinessEvent(key=nav, alive=True)
            await token.undeclare()
            await token.undeclare()  # idempotent
            assert await early.recv(T) == LivelinessEvent(key=sim, alive=False)
            await a.close()  # a process going away withdraws its tokens
            assert await early.recv(T) == LivelinessEvent(key=nav, alive=False)
            # `late` joined after `sim` appeared but still sees it go (zenoh semantics).
            assert await late.recv(T) == LivelinessEvent(key=sim, alive=False)
            assert await late.recv(T) == LivelinessEvent(key=nav, alive=False)
            del nav_token

    run(scenario())


def test_close_is_idempotent_and_ends_iteration(bus: Bus) -> None:
    async def scenario() -> None:
        a = await bus.open()
        sub = a.subscribe(KEYS.everything)
        watch = a.watch_liveliness(KEYS.alive_all)
        await a.declare_token(KEYS.alive("x"))
        assert (await watch.recv(T)).alive

        async def drain() -> int:
            return len([item async for item in sub])

        consumer = asyncio.create_task(drain())
        await asyncio.sleep(0)  # let the consumer start waiting (not synchronising with peers)
        await asyncio.wait_for(a.close(), T)
        await asyncio.wait_for(a.close(), T)
        assert await asyncio.wait_for(consumer, T) == 0
        with pytest.raises(EOFError):
            await watch.recv(T)
        with pytest.raises(RuntimeError, match="closed"):
            await a.publish(KEYS.pose, pose(0.0))

    run(scenario())


def test_subscription_close_stops_delivery(bus: Bus) -> None:
    async def scenario() -> None:
        async with transports(bus, 2) as (a, b):
            sub = b.subscribe(KEYS.pose)
            keep = b.subscribe(KEYS.pose)
            await ready(a, KEYS.pose)
            await sub.close()
            await sub.close()
            await a.publish(KEYS.pose, pose(1.0))
            assert await keep.recv(T) == (KEYS.pose, pose(1.0))
            with pytest.raises(EOFError):
                await sub.recv(T)

    run(scenario())


def test_wait_for_subscribers_times_out(bus: Bus) -> None:
    async def scenario() -> None:
        async with transports(bus, 1) as (a,):
            assert not await a.wait_for_subscribers("krr/nobody/listens", 0.2)

    run(scenario())


# --- across processes (zenoh only: the in-memory hub is one process by definition) ---------

CHILD_SUBSCRIBER = """
import asyncio, json, sys
from bus import codec
from bus.config import ZenohConfig
from bus.zenoh_transport import ZenohTransport
async def main(port, key, n):
    async with await ZenohTransport.open(ZenohConfig.loopback(port)) as bus:
        sub = bus.subscribe(key)
        print("ready", flush=True)
        for _ in range(n):
            k, msg = await sub.recv(20)
            print(json.dumps({"key": k, "msg": codec.to_json_obj(msg)}), flush=True)
asyncio.run(main(int(sys.argv[1]), sys.argv[2], int(sys.argv[3])))
"""

CHILD_TOKEN = """
import asyncio, sys
from bus.config import ZenohConfig
from bus.zenoh_transport import ZenohTransport
async def main(port, key):
    bus = await ZenohTransport.open(ZenohConfig.loopback(port))
    await bus.declare_token(key)
    print("ready", flush=True)
    await asyncio.sleep(60)
asyncio.run(main(int(sys.argv[1]), sys.argv[2]))
"""


def spawn(code: str, *args: object) -> subprocess.Popen[str]:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.Popen(
        [sys.executable, "-c", code, *map(str, args)], stdout=subprocess.PIPE, text=True,
        env=env, cwd=ROOT,
    )


async def read_line(proc: subprocess.Popen[str]) -> str:
    assert proc.stdout is not None
    line = await asyncio.wait_for(asyncio.to_thread(proc.stdout.readline), 20)
    assert line, f"child exited with {proc.poll()}"
    return line.strip()


def test_subscriber_in_another_process() -> None:
    port = free_port()

    async def scenario() -> None:
        async with await ZenohTransport.open(ZenohConfig.loopback(port)) as a:
            child = spawn(CHILD_SUBSCRIBER, port, "krr/robot1/**", 2)
            try:
                assert await read_line(child) == "ready"
                await ready(a, KEYS.pose)
                await a.publish(KEYS.pose, pose(1.0))
                await a.publish(KEYS.request, DeliveryRequest(stamp=2.0, text="hi"))
                first = json.loads(await read_line(child))
                second = json.loads(await read_line(child))
                assert first["key"] == KEYS.pose and first["msg"]["x"] == 1.0
                assert second["msg"]["schema"] == "krr.delivery_request/1"
                assert await asyncio.wait_for(asyncio.to_thread(child.wait), 20) == 0
            finally:
                child.kill()
                child.wait()

    run(scenario(), timeout=60)


def test_liveliness_sees_a_killed_process() -> None:
    port = free_port()
    key = KEYS.alive("sim")

    async def scenario() -> None:
        async with await ZenohTransport.open(ZenohConfig.loopback(port)) as a:
            watch = a.watch_liveliness(KEYS.alive_all)
            child = spawn(CHILD_TOKEN, port, key)
            try:
                assert await read_line(child) == "ready"
                assert await watch.recv(T) == LivelinessEvent(key=key, alive=True)
                child.send_signal(signal.SIGKILL)
                # A killed process's TCP links close at once, well within the lease.
                assert await watch.recv(T) == LivelinessEvent(key=key, alive=False)
            finally:
                child.kill()
                child.wait()

    run(scenario(), timeout=60)


def test_a_batch_period_that_is_not_positive_is_refused(bus: Bus) -> None:
    async def scenario() -> None:
        async with transports(bus, 1) as (a,):
            for bad in (0.0, -0.05):
                with pytest.raises(ValueError, match="batch_s must be positive"):
                    a.subscribe_raw(KEYS.pose, batch_s=bad)

    run(scenario())
