"""A request while the robot learns: the reply comes first, the learning is folded in after."""

from __future__ import annotations

import asyncio
from pathlib import Path

from runtime_harness import RuntimeProcess, deliver_typed, is_line, watched_bus

from bus.messages import KnowledgeUpdate

TRUTH = ("coke", "room2", "bob")
ENDLESS_SESSION = ["--learn-chunk", "1000000"]
"""A session that runs until a request cuts it: the request is sure to meet it running."""







def test_a_request_while_learning_is_answered_before_the_session_is_written(
        tmp_path: Path) -> None:
    """Order of events, not a time: the robot's first line of the delivery comes before the
    interrupted session's write-back is announced (console line and `knowledge` update), and
    the next delivery talks with the policy solved from that session's knowledge."""

    async def main() -> tuple[list[dict[str, object]], int, list[KnowledgeUpdate]]:
        async with watched_bus() as (port, got, _hub):
            rt = RuntimeProcess(["--sim", "grid", *ENDLESS_SESSION], port, tmp_path / "state")
            await rt.start(stdin=True)
            await rt.wait_event(lambda d: str(d.get("text", "")).startswith("ready"), 180)
            await rt.wait_event(is_line("learning", state="started"), 60)
            seen, first = await deliver_typed(rt, TRUTH, "d1")
            assert first["state"] == "done", first
            ended = await rt.wait_line(is_line("info", ended="interrupted"), 60, start=seen)
            await deliver_typed(rt, TRUTH, "d2")
            await got.wait_for("knowledge", lambda ms: any(
                m.version == ended["kb_version"] for m in ms), 30)
            await rt.close_stdin()
            assert await rt.wait(timeout=60) == 0, rt.stderr.decode()[-2000:]
            return rt.lines, seen, got.of("knowledge")

    lines, seen, updates = asyncio.run(main())
    after = list(enumerate(lines))[seen:]
    first_say = next(i for i, d in after if d.get("event") == "say")
    ended_at, ended = next((i, d) for i, d in after if d.get("ended") == "interrupted")
    assert first_say < ended_at, lines[seen:ended_at + 1]
    assert ended["resolved"] is True
    version = ended["kb_version"]
    assert any(u.version == version for u in updates)
    starts = [d for d in lines if str(d.get("text", "")).startswith("delivery ")]
    assert [d["text"] for d in starts] == ["delivery d1 (console)", "delivery d2 (console)"]
    assert starts[0]["policy_version"] < version == starts[1]["policy_version"], starts
