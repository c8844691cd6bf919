"""Builders of the runtime's pieces: dialog model and policy, navigation stack, simulator argv.

The functions here are pure builders; `assistant.runtime.knowledge.RobotKnowledge` calls
`runtime_policy` whenever the knowledge base changes, `chat` builds the same `dialog_model`,
and the benchmarks time `runtime_policy` as the runtime runs it.
"""

from __future__ import annotations

import numpy as np

from assistant.dialog.kb_model import model_from_kb
from assistant.dialog.policy import DialogPolicy, compute_policy
from assistant.dialog.pomdp import TYPED, DialogModel, ObservationParams
from assistant.dialog.serve_model import from_knowledge_base
from assistant.runtime.settings import InputMode, RunSettings
from nav.navigator import NavStack, PolicyProvider
from reasoning.protocols import KnowledgeSource
from sim_world.map_model import OfficeMap


def dialog_model(kb: KnowledgeSource, office: OfficeMap, params: ObservationParams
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


def runtime_policy(kb: KnowledgeSource, office: OfficeMap, params: ObservationParams,
                   seed: int | np.random.SeedSequence) -> DialogPolicy:
    """The dialog policy `run` solves after every knowledge update (`RobotKnowledge`).

    The solver also starts from every partial opening ("bring a coke"): people name fewer
    slots than the channel model expects. `seed` starts the solver's Generator afresh (the
    runtime passes its policy-solve stream, `assistant.seeds.Streams.policy`).
    """
    return compute_policy(dialog_model(kb, office, params), np.random.default_rng(seed),
                          partial_openings=True)


def channel_of(input_mode: InputMode) -> ObservationParams:
    """The recognition channel the dialog model assumes for `RunSettings.input`.

    Typed input (text, script) is parsed exactly (`assistant.dialog.pomdp.TYPED`); speech
    (audio, mic) has the recogniser's error rates (`ObservationParams()`'s defaults).
    """
    return TYPED if input_mode.typed else ObservationParams()


def build_nav_stack(office: OfficeMap, policy_for: PolicyProvider) -> NavStack:
    """The navigation stack of the robot, planning with the knowledge base's task MDP."""
    regions = office.anchors()
    return NavStack(office.free, office.cell_size, office.shop.anchor, regions,
                    policy_for=policy_for)


def relocalise_at_shop(stack: NavStack, office: OfficeMap) -> None:
    """A (new) simulator came up: it starts the robot in the shop, so relocalise there."""
    stack.navigator.cancel(0.0, stack.cell)
    stack.reset_pose(office.shop.anchor)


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
    hub = () if settings.zenoh_config is not None else (f"tcp/127.0.0.1:{settings.bus_port}",)
    for endpoint in settings.connect or hub:
        argv += ["--connect", endpoint]
    if settings.client and settings.zenoh_config is None:
        argv.append("--client")
    if settings.gui:
        argv.append("--gui")
    if settings.realtime:
        argv.append("--realtime")
    return argv
