"""What the runtime knows and decides with: map, knowledge base, dialog policy, idle learner.

`Brain` owns the pieces that change when the robot learns: after idle learning writes new
pr-atoms, the knowledge base is reloaded, T^D recomputed and the dialog policy re-solved (in a
thread: plingo and the solver block), so the next delivery already asks differently.
"""

from __future__ import annotations

import asyncio
import threading
from collections.abc import Mapping
from typing import Any

import numpy as np

from assistant.dialog.kb_model import model_from_kb
from assistant.dialog.policy import DialogPolicy, compute_policy
from assistant.dialog.pomdp import TYPED, DialogModel, ObservationParams
from assistant.dialog.serve_model import from_knowledge_base
from assistant.runtime.console import Console
from assistant.runtime.publish import RuntimePublisher
from assistant.runtime.settings import RunSettings
from nav.navigator import NavStack
from reasoning.construction import DELIVERY_LEG
from reasoning.kb import KnowledgeBase
from reasoning.learning import IdleLearner, LearnConfig, LearnReport
from sim_world.map_model import OfficeMap
from sim_world.office_map import load_map
from speech.protocols import Expectation, PromptKind, Recognition
from speech.text_frontend import TextRecognizer

LEARN_CHUNK = 20
"""Episodes per idle-learning session: each session ends with a write-back (a checkpoint), so
a crash loses at most one session, and the dialog policy follows the learning as it goes."""

def dialog_model(kb: KnowledgeBase, office: OfficeMap, params: ObservationParams
                 ) -> DialogModel:
    """The dialog POMDP a person talks to (`run`, `chat`), from the knowledge base's learning.

    The serve reward also counts the expected moves of every leg, so a wrong serve to an easy
    room is not free (with T^D alone it costs nothing when that room's legs always succeed, and
    the policy happily serves it), and a wrong serve costs `serve_model.WRONG_SERVE_PENALTY`:
    a person handed the wrong item waits for a second trip (the experiments use the same
    reward).
    """
    nav = from_knowledge_base(kb, office, "knowledge base")
    reqs = kb.requests()
    extra = nav.serve_extra(reqs)
    return model_from_kb(kb, params, delivery_success=nav.delivery_success(reqs),
                         serve_extra=extra)


def runtime_policy(kb: KnowledgeBase, office: OfficeMap, params: ObservationParams,
                   seed: int) -> DialogPolicy:
    """The dialog policy `run` solves after every knowledge update (`Brain.rebuild_policy`).

    The solver also starts from every partial opening ("bring a coke"): people name fewer
    slots than the channel model expects.
    """
    return compute_policy(dialog_model(kb, office, params), np.random.default_rng(seed),
                          partial_openings=True)


def channel_of(input_mode: str) -> ObservationParams:
    """The recognition channel the dialog model assumes for `RunSettings.input`.

    Typed input ("text", "script") is parsed exactly (`assistant.dialog.pomdp.TYPED`); speech
    ("audio", "mic") has the recogniser's error rates (`ObservationParams()`'s defaults).
    """
    return TYPED if input_mode in ("text", "script") else ObservationParams()


class Brain:
    """The robot's knowledge and policies, rebuilt whenever the knowledge base changes."""

    def __init__(self, settings: RunSettings, office: OfficeMap, kb: KnowledgeBase,
                 params: ObservationParams | None = None) -> None:
        self.settings = settings
        self.office = office
        self.kb = kb
        self.params = params or ObservationParams()
        self.text = TextRecognizer(kb.vocabulary)
        self.policy: DialogPolicy
        self.stack: NavStack | None = None
        self.learner: Any = None
        self._learn_thread: threading.Thread | None = None
        self._learn_stop = threading.Event()
        self.learning_done = asyncio.Event()
        """Set (on the loop) when an idle-learning session ends by itself or is stopped."""
        self._loop: asyncio.AbstractEventLoop | None = None
        self.reports: list[LearnReport] = []
        """Idle-learning sessions so far (the newest last)."""
        self._policy_version = -1
        self._policies: dict[tuple[int, tuple[int, int], tuple[tuple[str, str], ...]],
                             np.ndarray] = {}
        self._lock = threading.Lock()

    @classmethod
    def load(cls, settings: RunSettings) -> Brain:
        """Load map and knowledge base (blocking); `rebuild_policy` solves the first policy."""
        c = settings.common
        office = load_map(c.map_path)
        if settings.br is not None:
            office = office.with_blocking_rate(settings.br)
        kb = KnowledgeBase.load(office, c.kb_paths, c.state_dir)
        brain = cls(settings, office, kb, channel_of(settings.input))
        if settings.learn:
            brain.learner = IdleLearner(kb, np.random.default_rng(c.seed),
                                        LearnConfig(episodes=LEARN_CHUNK))
        return brain

    def rebuild_policy(self) -> bool:
        """Re-solve the dialog policy if the knowledge base version changed; True if it did."""
        with self._lock:
            if self.kb.version == self._policy_version:
                return False
            self.policy = runtime_policy(self.kb, self.office, self.params,
                                         self.settings.common.seed)
            self._policy_version = self.kb.version
            return True

    def recognize_text(self, text: str) -> Recognition:
        """A typed or bus request under the opening grammar."""
        return self.text.recognize(text, Expectation(PromptKind.REQUEST))

    def policy_for(self, goal: tuple[int, int], factors: Mapping[str, str]) -> np.ndarray:
        """Navigation policy to `goal` on the task MDP reasoned from the knowledge base."""
        key = (self.kb.version, goal, tuple(sorted(factors.items())))
        cached = self._policies.get(key)
        if cached is None:
            evidence = {k: [v] for k, v in factors.items()} or None
            mdp = self.kb.navigation_model(evidence).with_goal(goal)
            cached = DELIVERY_LEG.policy(mdp)
            if len(self._policies) > 64:
                self._policies.clear()
            self._policies[key] = cached
        return cached

    def on_sim_back(self) -> None:
        """A (new) simulator came up: it starts the robot in the shop, so relocalise there."""
        if self.stack is not None:
            self.stack.navigator.cancel(0.0, self.stack.cell)
            self.stack.reset_pose(self.office.shop.anchor)

    # --- idle learning ------------------------------------------------------------------

    def learn_first(self, episodes: int) -> LearnReport | None:
        """A first learning session when the knowledge base has learned nothing yet (blocking).

        Without it every navigation context is unknown (uniform outcomes in P-log), every
        delivery looks hopeless and the dialog policy has nothing to weigh; so a fresh robot
        practises first, as the paper's robot does before its experiments.
        """
        if self.learner is None or self.kb.learned().table():
            return None
        report: LearnReport = IdleLearner(
            self.kb, np.random.default_rng(self.settings.common.seed),
            LearnConfig(episodes=episodes)).run(None)
        with self._lock:
            self.reports.append(report)
        self.rebuild_policy()
        return report

    def start_learning(self) -> None:
        """Start idle-time learning in a thread (no-op when disabled or already running)."""
        if not self.settings.learn or self.learner is None:
            return
        if self._learn_thread is not None and self._learn_thread.is_alive():
            return
        if self.reports and self.reports[-1].ended == "converged":
            return  # every task has converged: nothing left to practise
        budget = self.settings.learn_budget
        if budget and sum(len(r.episodes) for r in self.reports) >= budget:
            return
        self._learn_stop.clear()
        self.learning_done.clear()
        self._loop = asyncio.get_running_loop()
        self._learn_thread = threading.Thread(
            target=self._learn, name="idle-learning", daemon=True)
        self._learn_thread.start()

    def _learn(self) -> None:
        try:
            report: LearnReport = self.learner.run(self._learn_stop)
            with self._lock:
                self.reports.append(report)
        finally:
            if self._loop is not None:
                self._loop.call_soon_threadsafe(self.learning_done.set)

    async def stop_learning(self, publisher: RuntimePublisher | None,
                            console: Console | None) -> None:
        """Interrupt learning; the learner writes what it knows so far; rebuild the policy."""
        thread = self._learn_thread
        if thread is None:
            return
        self._learn_stop.set()
        await asyncio.to_thread(thread.join)
        self._learn_thread = None
        changed = await asyncio.to_thread(self.rebuild_policy)
        report = self.reports[-1] if self.reports else None
        if report is None:
            return
        episodes = sum(len(r.episodes) for r in self.reports)
        message = (f"idle learning {report.ended} after {len(report.episodes)} episodes "
                   f"({episodes} in all); "
                   f"knowledge base v{self.kb.version}"
                   + ("; dialog policy re-solved" if changed else ""))
        if console is not None:
            console.info(message)
        if publisher is not None:
            await publisher.knowledge(self.kb.version, learned_rates(self.kb), episodes,
                                      sum(r.steps for r in self.reports), message)


def learned_rates(kb: KnowledgeBase) -> list[tuple[str, float, int, dict[str, str]]]:
    """Success rate per (area, factor values), pooled over moves, for the ``knowledge`` key."""
    pooled: dict[tuple[str, tuple[tuple[str, str], ...]], list[int]] = {}
    for ctx, counts in kb.learned().table().items():
        acc = pooled.setdefault((ctx.area, tuple(ctx.factors)), [0, 0])
        acc[0] += int(counts[0])
        acc[1] += int(sum(counts))
    return [(area, ok / n, n, dict(f)) for (area, f), (ok, n) in sorted(pooled.items()) if n]


def build_nav_stack(brain: Brain) -> NavStack:
    """The navigation stack of the robot, planning with the knowledge base's task MDP."""
    office = brain.office
    regions = {"shop": office.shop.anchor, **{n: r.anchor for n, r in office.rooms.items()}}
    stack = NavStack(office.free, office.cell_size, office.shop.anchor, regions,
                     policy_for=brain.policy_for)
    brain.stack = stack
    return stack


def sim_argv(settings: RunSettings) -> list[str]:
    """Arguments of the simulator child (`krr-assistant sim ...`)."""
    c = settings.common
    argv = ["--robot", settings.robot, "--seed", str(c.seed)]
    if c.map_path is not None:
        argv += ["--map", str(c.map_path)]
    if settings.br is not None:
        argv += ["--br", str(settings.br)]
    if settings.zenoh_config is not None:
        argv += ["--zenoh-config", str(settings.zenoh_config)]
    else:
        argv += ["--connect", f"tcp/127.0.0.1:{settings.bus_port}"]
    if settings.gui:
        argv.append("--gui")
    if settings.realtime:
        argv.append("--realtime")
    return argv
