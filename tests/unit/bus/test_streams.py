import asyncio

import pytest

from bus import codec
from bus.messages import CmdVel, Pose
from bus.protocols import BadPayload, LivelinessWatch, Subscription
from bus.streams import BoundedStream, QueueLivelinessWatch, QueueSubscription


def test_bounded_stream_drops_oldest_and_drains_after_finish() -> None:
    async def scenario() -> None:
        s: BoundedStream[int] = BoundedStream(3)
        for i in range(5):
            s.push(i)
        assert s.dropped == 2
        s.finish()
        s.push(99)  # ignored once finished
        assert [await s.get() for _ in range(3)] == [2, 3, 4]
        with pytest.raises(EOFError):
            await s.get()

    asyncio.run(asyncio.wait_for(scenario(), 5))


def test_waiting_consumer_wakes_on_push_and_on_finish() -> None:
    async def scenario() -> None:
        s: BoundedStream[str] = BoundedStream(1)
        waiter = asyncio.create_task(s.get())
        await asyncio.sleep(0)
        s.push("x")
        assert await asyncio.wait_for(waiter, 1) == "x"
        waiter = asyncio.create_task(s.get())
        await asyncio.sleep(0)
        s.finish()
        with pytest.raises(EOFError):
            await asyncio.wait_for(waiter, 1)

    asyncio.run(asyncio.wait_for(scenario(), 5))


def test_maxsize_must_be_positive() -> None:
    with pytest.raises(ValueError, match="at least 1"):
        BoundedStream(0)


def test_subscription_decodes_lazily_and_reports_bad_payloads() -> None:
    closed: list[bool] = []

    async def scenario() -> None:
        sub = QueueSubscription("k", expected=CmdVel, maxsize=4,
                                on_close=lambda: closed.append(True))
        assert isinstance(sub, Subscription)
        cmd = CmdVel(stamp=1.0, v=0.1, omega=0.0)
        sub.deliver("k", codec.encode(cmd))
        sub.deliver("k", codec.encode(Pose(stamp=0.0, x=0, y=0, theta=0, cell=(0, 0))))
        sub.deliver("k", b"\x00" * 10_000)
        assert await sub.recv(1) == ("k", cmd)
        _, wrong = await sub.recv(1)
        assert isinstance(wrong, BadPayload) and "expected schema" in wrong.error
        _, junk = await sub.recv(1)
        assert isinstance(junk, BadPayload) and len(junk.payload) == 4096
        with pytest.raises(TimeoutError):
            await sub.recv(0.01)
        await sub.close()
        await sub.close()
        assert closed == [True]
        assert [item async for item in sub] == []

    asyncio.run(asyncio.wait_for(scenario(), 5))


def test_watch_is_a_liveliness_watch() -> None:
    async def scenario() -> None:
        w = QueueLivelinessWatch("k/*", 2, lambda: None)
        assert isinstance(w, LivelinessWatch)
        async with w:
            pass
        with pytest.raises(EOFError):
            await w.recv(1)

    asyncio.run(asyncio.wait_for(scenario(), 5))


def test_zero_timeout_polls_without_yielding_to_the_loop() -> None:
    async def scenario() -> None:
        sub = QueueSubscription("k", expected=CmdVel, maxsize=4, on_close=lambda: None)
        ran: list[str] = []
        loop = asyncio.get_running_loop()
        loop.call_soon(ran.append, "other")  # would run if recv yielded
        with pytest.raises(TimeoutError):
            await sub.recv(timeout=0.0)
        cmd = CmdVel(stamp=1.0, v=0.1, omega=0.0)
        sub.deliver("k", codec.encode(cmd))
        assert await sub.recv(timeout=0.0) == ("k", cmd)
        assert ran == []
        await sub.close()
        with pytest.raises(EOFError):
            await sub.recv(timeout=0.0)
        watch = QueueLivelinessWatch("k/*", 2, lambda: None)
        with pytest.raises(TimeoutError):
            await watch.recv(timeout=0.0)
        await watch.close()
        with pytest.raises(EOFError):
            await watch.recv(timeout=0.0)
        assert ran == []

    asyncio.run(asyncio.wait_for(scenario(), 5))


def test_waiting_recv_wakes_on_delivery_before_its_timeout() -> None:
    async def scenario() -> None:
        sub = QueueSubscription("k", expected=CmdVel, maxsize=4, on_close=lambda: None)
        cmd = CmdVel(stamp=2.0, v=0.0, omega=0.3)
        asyncio.get_running_loop().call_soon(sub.deliver, "k", codec.encode(cmd))
        assert await sub.recv(timeout=5.0) == ("k", cmd)
        await sub.close()

    asyncio.run(asyncio.wait_for(scenario(), 5))


def test_take_ready_returns_what_is_queued_without_yielding() -> None:
    async def scenario() -> None:
        sub = QueueSubscription("k", expected=CmdVel, maxsize=4, on_close=lambda: None)
        ran: list[str] = []
        asyncio.get_running_loop().call_soon(ran.append, "other")  # would run on a yield
        assert sub.take_ready() == []
        cmds = [CmdVel(stamp=float(i), v=0.1, omega=0.0) for i in range(3)]
        for c in cmds:
            sub.deliver("k", codec.encode(c))
        sub.deliver("k", b"not json")
        got = sub.take_ready()
        assert [m for _, m in got[:3]] == cmds and isinstance(got[3][1], BadPayload)
        assert sub.pending() == 0 and sub.take_ready() == [] and ran == []
        await sub.close()
        assert sub.take_ready() == []

    asyncio.run(asyncio.wait_for(scenario(), 5))
