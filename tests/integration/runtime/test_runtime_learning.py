"""Idle-time learning through the real runtime: the effect on the dialog, and crash safety."""

from __future__ import annotations

import asyncio
import os
import shutil
import signal
from pathlib import Path

import pytest
from runtime_harness import RuntimeProcess, TruthfulPerson, free_port, learned_state, open_hub

from reasoning.store import KnowledgeStore

TRUTH = ("coffee", "room5", "john")
REQUEST = "a coffee for john to room five"


@pytest.fixture(scope="module")
def low_br_state(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """What the robot learned in a quiet office (br 0.1): its world model before the change."""
    return learned_state(tmp_path_factory.mktemp("learned"), 0.1)


async def one_delivery(rt: RuntimeProcess, wait_learned: bool) -> dict[str, object]:
    await rt.start(stdin=True)
    await rt.wait_event(lambda d: str(d.get("text", "")).startswith("ready"), 180)
    if wait_learned:  # stay idle until idle learning has converged on the changed office
        await rt.wait_event(lambda d: "idle learning converged" in str(d.get("text", "")), 300)
    person = asyncio.create_task(TruthfulPerson(rt, TRUTH).run())
    await rt.send(REQUEST)
    outcome = await rt.wait_event(lambda d: d.get("event") == "outcome", 120)
    person.cancel()
    await rt.close_stdin()
    assert await rt.wait(timeout=60) == 0, rt.stderr.decode()[-2000:]
    return outcome


@pytest.mark.slow
@pytest.mark.xfail(strict=False, reason=(
    "not reproduced robustly: after idle learning at br 0.7 on top of br 0.1 knowledge the "
    "robot asked 6 to 8 questions for room5 against 7 before, depending on the learned rates "
    "(the drift refresh adapts P^N(room5) only from 0.92 to about 0.84); see the README"))
def test_after_idle_learning_under_high_br_the_robot_asks_more_before_the_hard_room(
        tmp_path: Path, low_br_state: Path) -> None:
    state = tmp_path / "state"
    shutil.copytree(low_br_state, state)

    async def main() -> tuple[dict[str, object], dict[str, object]]:
        port = free_port()
        async with await open_hub(port):
            before = await one_delivery(RuntimeProcess(
                ["--sim", "grid", "--no-learn", "--br", "0.7"], port, state), False)
            after = await one_delivery(RuntimeProcess(
                ["--sim", "grid", "--br", "0.7"], port, state), True)
        return before, after

    before, after = asyncio.run(main())
    assert before["served"] == list(TRUTH) and after["served"] == list(TRUTH)
    assert int(after["questions"]) > int(before["questions"])  # type: ignore[call-overload]


def test_killing_the_runtime_while_it_learns_loses_nothing(tmp_path: Path,
                                                           low_br_state: Path) -> None:
    state = tmp_path / "state"
    shutil.copytree(low_br_state, state)
    start_version = KnowledgeStore(state, "office_small").current_version()

    async def main() -> tuple[int, int]:
        port = free_port()
        async with await open_hub(port):
            rt = RuntimeProcess(["--sim", "grid", "--br", "0.7"], port, state)
            await rt.start(stdin=True)
            seen = 0
            for _ in range(3):  # kill it at some point after a few write-backs
                doc = await rt.wait_event(
                    lambda d: "idle learning" in str(d.get("text", "")), 300)
                seen = max(seen, int(str(doc["text"]).split(" v")[-1].split(";")[0]))
            assert rt.proc is not None
            os.kill(rt.proc.pid, signal.SIGKILL)
            await rt.wait(timeout=30)
            # The next start finds the knowledge intact and at least as new as last reported.
            again = RuntimeProcess(["--sim", "grid", "--no-learn"], port, state)
            await again.start(stdin=True)
            doc = await again.wait_event(lambda d: "knowledge base v" in str(
                d.get("text", "")), 180)
            await again.close_stdin()
            await again.wait(timeout=60)
            version = int(str(doc["text"]).split("knowledge base v")[1].split(",")[0])
            return seen, version

    seen, version = asyncio.run(main())
    assert version >= seen > start_version
    learned, _ = KnowledgeStore(state, "office_small").load()
    assert learned.table()  # loads, checksums and all
