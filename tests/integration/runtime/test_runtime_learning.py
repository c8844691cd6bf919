"""Idle-time learning through the real runtime: the effect on the dialog, and crash safety."""

from __future__ import annotations

import asyncio
import os
import shutil
import signal
from pathlib import Path

import pytest
from runtime_harness import RuntimeProcess, TruthfulPerson, free_port, learned_state, open_hub

from bus.keys import Keys
from bus.messages import KnowledgeUpdate
from reasoning.store import KnowledgeStore
from speech.phrases import request_sentence

ROOM5 = [(item, "room5", person) for item in ("coke", "coffee", "soda")
         for person in ("john", "bob")]


PAPER_ROUTES = (Path(__file__).resolve().parents[3] / "experiments" / "maps"
                / "office_paper_routes.toml")
"""The office of the dialog experiments: every route crosses a blocking area, and walkers there
mostly delay the robot rather than trap it (see the map's header)."""


@pytest.fixture(scope="module")
def low_br_state_paper_routes(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """What the robot learned in the experiments' office at br 0.1."""
    return learned_state(tmp_path_factory.mktemp("learned-paper"), 0.1, map_path=PAPER_ROUTES)


@pytest.fixture(scope="module")
def low_br_state(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """What the robot learned in a quiet office (br 0.1): its world model before the change."""
    return learned_state(tmp_path_factory.mktemp("learned"), 0.1)


LEARN_BUDGET = 600
"""Idle-learning episodes at br 0.7 at most before the second round of deliveries."""


def _learned_enough(doc: dict[str, object]) -> bool:
    """The runtime's report of a learning session that leaves nothing more to learn."""
    if "ended" not in doc:
        return False
    return doc["ended"] == "converged" or int(str(doc["episodes"])) >= LEARN_BUDGET


async def room5_deliveries(rt: RuntimeProcess, wait_learned: bool) -> list[dict[str, object]]:
    """Every request to room5, one after the other, each answered by a truthful person."""
    await rt.start(stdin=True)
    await rt.wait_event(lambda d: str(d.get("text", "")).startswith("ready"), 180)
    if wait_learned:  # stay idle until idle learning has spent its budget on the changed office
        await rt.wait_event(_learned_enough, 600)
    outcomes = []
    for truth in ROOM5:
        seen = len(rt.lines)
        person = asyncio.create_task(TruthfulPerson(rt, truth).run(start=seen))
        await rt.send(request_sentence(truth[0], truth[1], truth[2]))
        outcomes.append(await rt.wait_event(
            lambda d, n=seen: d.get("event") == "outcome" and rt.lines.index(d) >= n, 120))
        person.cancel()
    await rt.close_stdin()
    assert await rt.wait(timeout=60) == 0, rt.stderr.decode()[-2000:]
    return outcomes


def test_after_idle_learning_under_high_br_the_robot_asks_more_before_the_hard_room(
        tmp_path: Path, low_br_state_paper_routes: Path) -> None:
    """Knowledge from br 0.1, then the office changes to br 0.7: the questions the robot asks
    before delivering to room5, summed over the six room5 requests, with no learning vs after
    idle learning. One dialog moves by whole questions; the sum shows the policy's shift.

    The office is the dialog experiments', where room5's deliveries get harder at br 0.7 but
    stay worth making: asking pays where a wrong delivery costs a second trip that will likely
    succeed (where deliveries almost always fail, being right about one is worth little and
    the value of asking falls again). The person types, so the robot assumes the typed channel
    (`assistant.dialog.pomdp.TYPED`): before learning it serves a fully named request at once;
    once idle learning has seen the harder room5 it confirms before delivering there.
    """
    state = tmp_path / "state"
    shutil.copytree(low_br_state_paper_routes, state)
    office = ["--sim", "grid", "--map", str(PAPER_ROUTES), "--br", "0.7"]

    async def main() -> tuple[list[dict[str, object]], list[dict[str, object]]]:
        port = free_port()
        async with await open_hub(port):
            before = await room5_deliveries(RuntimeProcess(
                [*office, "--no-learn"], port, state), False)
            after = await room5_deliveries(RuntimeProcess(
                [*office, "--learn-budget", str(LEARN_BUDGET)], port, state), True)
        return before, after

    before, after = asyncio.run(main())
    assert [o["served"] for o in before] == [list(t) for t in ROOM5]
    assert [o["served"] for o in after] == [list(t) for t in ROOM5]
    asked_before = sum(int(o["questions"]) for o in before)  # type: ignore[call-overload]
    asked_after = sum(int(o["questions"]) for o in after)  # type: ignore[call-overload]
    print(f"questions before room5 deliveries: {asked_before} before, {asked_after} after")
    assert asked_after > asked_before, (asked_before, asked_after)


def test_killing_the_runtime_while_it_learns_loses_nothing(tmp_path: Path,
                                                           low_br_state: Path) -> None:
    """Each learning session ends with a write-back, so a crash loses at most the session in
    progress: after SIGKILL the next start loads every version the bus announced."""
    state = tmp_path / "state"
    shutil.copytree(low_br_state, state)
    start_version = KnowledgeStore(state, "office_small").current_version()

    async def main() -> tuple[list[int], int]:
        port = free_port()
        async with await open_hub(port) as hub:
            updates = hub.subscribe(Keys().knowledge, expected=KnowledgeUpdate, maxsize=1000)
            rt = RuntimeProcess(["--sim", "grid", "--br", "0.7"], port, state)
            await rt.start(stdin=True)
            announced = []
            while len(announced) < 3:  # kill it after a few write-backs
                _key, msg = await updates.recv(timeout=300)
                assert isinstance(msg, KnowledgeUpdate)
                announced.append(msg.version)
            await updates.close()
            assert rt.proc is not None
            os.kill(rt.proc.pid, signal.SIGKILL)
            await rt.wait(timeout=30)
            again = RuntimeProcess(["--sim", "grid", "--no-learn"], port, state)
            await again.start(stdin=True)
            doc = await again.wait_event(lambda d: "kb_version" in d, 180)
            await again.close_stdin()
            await again.wait(timeout=60)
            return announced, int(doc["kb_version"])

    announced, version = asyncio.run(main())
    assert announced == sorted(announced) and announced[0] > start_version
    assert version >= announced[-1]
    learned, _ = KnowledgeStore(state, "office_small").load()
    assert learned.table()  # loads, checksums and all
