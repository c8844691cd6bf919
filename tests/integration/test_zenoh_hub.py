"""The 7447 hub scheme on a test port: who listens, who connects, and what survives the hub."""

from __future__ import annotations

import asyncio

from bus.config import ZenohConfig
from bus.keys import Keys
from bus.messages import DeliveryRequest, TaskEvent, TaskState
from bus.zenoh_transport import ZenohTransport
from tests.fixtures.net import free_port

K = Keys()
T = 15.0  # seconds: re-joining a restarted hub takes up to one retry period (1 s)


def event(n: int) -> TaskEvent:
    return TaskEvent(stamp=float(n), task_id="d1", state=TaskState.SERVING, progress=n / 10)


def test_hub_scheme_survives_the_hub_and_serves_outside_clients() -> None:
    port = free_port()
    cfg = ZenohConfig.loopback(port)

    async def scenario() -> None:
        hub = await ZenohTransport.open(cfg)
        b = await ZenohTransport.open(cfg)
        c = await ZenohTransport.open(cfg)
        try:
            assert (hub.role, b.role, c.role) == ("hub", "member", "member")
            sub = b.subscribe(K.task)
            assert await c.wait_for_subscribers(K.task, T)
            await c.publish(K.task, event(1))
            assert (await sub.recv(T))[1] == event(1)

            await hub.close()  # the hub process goes away: members linked directly by gossip
            await c.publish(K.task, event(2))
            assert (await sub.recv(T))[1] == event(2)

            async with await ZenohTransport.open(cfg) as new_hub:
                assert new_hub.role == "hub"  # the next process takes the port over
                outside = ZenohConfig(hub=f"tcp/127.0.0.1:{port}", mode="client")
                async with await ZenohTransport.open(outside) as client:
                    seen = client.subscribe(K.request)
                    # c re-joins the new hub and sees the client's subscription through it.
                    assert await c.wait_for_subscribers(K.request, T)
                    hello = DeliveryRequest(stamp=3.0, text="a coke for bob")
                    await c.publish(K.request, hello)
                    assert await seen.recv(T) == (K.request, hello)
                    await c.publish(K.task, event(3))
                    assert (await sub.recv(T))[1] == event(3)
        finally:
            for t in (hub, b, c):
                await t.close()

    asyncio.run(asyncio.wait_for(scenario(), 60))
