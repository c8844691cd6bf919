"""Builders of the runtime's pieces: dialog model and policy, navigation stack, simulator argv.

The functions here are pure builders; `assistant.runtime.knowledge.RobotKnowledge` calls
`runtime_policy` whenever the knowledge base changes, `chat` builds the same `dialog_model`,
and the benchmarks time `runtime_policy` as the runtime runs it.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from assistant.dialog.calibrated import params_from
from assistant.dialog.kb_model import model_from_kb
from assistant.dialog.policy import DialogPolicy, compute_policy, warm_policy
from assistant.dialog.pomdp import TYPED, DialogModel, ObservationParams
from assistant.dialog.protocols import Policy
from assistant.dialog.scaled import ScaledPolicy
from assistant.dialog.scaled import solve as solve_scaled
from assistant.dialog.scaled_model import ScaledModel, build_scaled, request_grid
from assistant.dialog.serve_model import from_knowledge_base, room_serve
from assistant.runtime.settings import InputMode, RunSettings
from assistant.settings import DialogKind
from nav.navigator import NavStack, PolicyProvider
from reasoning.protocols import KnowledgeSource
from sim_world.map_model import OfficeMap
from speech.calibration import load as load_calibration
from speech.calibration import shipped
from speech.protocols import Vocabulary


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


def scaled_dialog_model(kb: KnowledgeSource, office: OfficeMap, params: ObservationParams,
                        assumed_success: float | None = None) -> ScaledModel:
    """The same dialog as `dialog_model` for the scaled manager: no [n, n] array anywhere.

    The prior comes from `request_prior_factored` (exact where the program allows it), P^N per
    room from the knowledge base's navigation table, the moves from the planned legs
    (`serve_model.room_serve`). `assumed_success`: P^N of every leg before anything is learned
    (`chat`'s fallback; the paper's serve reward alone, as the flat fallback).
    """
    v = kb.vocabulary
    rooms = list(v.rooms)
    room_of = request_grid(v)[:, 1]
    if assumed_success is not None:
        serve = room_serve(room_of, rooms, lambda s, g: assumed_success)
    else:
        nav = from_knowledge_base(kb, office, "knowledge base", with_td=False)
        serve = room_serve(room_of, rooms, kb.navigation_success, nav)
    return build_scaled(v, kb.request_prior_factored(), serve, params)


def runtime_policy(kb: KnowledgeSource, office: OfficeMap, params: ObservationParams,
                   seed: int | np.random.SeedSequence, previous: Policy | None = None,
                   dialog: DialogKind = DialogKind.FLAT) -> Policy:
    """The dialog policy `run` solves after every knowledge update (`RobotKnowledge`).

    The solver also starts from every partial opening ("bring a coke"): people name fewer
    slots than the channel model expects. `seed` starts the solver's Generator afresh (the
    runtime passes its policy-solve stream, `assistant.seeds.Streams.policy`). The cold solve
    keeps its plans, so a later knowledge update re-solves warm from `previous`
    (`assistant.dialog.warm`): the same channel, only T^D changed. `dialog` picks the manager
    (`DialogKind.resolve` by the number of requests); the scaled one always solves afresh
    (milliseconds).
    """
    if dialog.resolve(len(kb.requests())) is DialogKind.SCALED:
        space = scaled_dialog_model(kb, office, params)
        scaled: ScaledPolicy[ScaledModel] = solve_scaled(space, space,
                                                         np.random.default_rng(seed))
        return scaled
    model = dialog_model(kb, office, params)
    if (isinstance(previous, DialogPolicy) and previous.plans is not None
            and previous.model.params == params):
        return warm_policy(model, previous)
    return compute_policy(model, np.random.default_rng(seed), partial_openings=True,
                          record_plans=True)


def channel_of(input_mode: InputMode) -> ObservationParams:
    """The recognition channel the dialog model assumes for `RunSettings.input`.

    Typed input (text, script) is parsed exactly (`assistant.dialog.pomdp.TYPED`); speech
    (audio, mic) has the recogniser's error rates (`ObservationParams()`'s defaults).
    """
    return TYPED if input_mode.typed else ObservationParams()


ASSUMED = "assumed"
"""``--calibration assumed``: the assumed speech channel, `ObservationParams()`."""


def speech_channel(calibration: str | None, asr: str, vocabulary: Vocabulary
                   ) -> tuple[ObservationParams, str]:
    """The speech channel of `run --audio/--mic` and `chat --calibration`, and how to say it.

    A calibration file given (``--calibration FILE``) is read and checked against the knowledge
    base's vocabulary; without one the recogniser's shipped calibration is used
    (`speech.calibration.shipped`), and the assumed channel where none is shipped or
    ``--calibration assumed`` asks for it.

    Raises:
        BadInputError: A missing, malformed or mismatched calibration file (one line).
    """
    if calibration == ASSUMED:
        return ObservationParams(), ASSUMED_TEXT
    if calibration is not None:
        cal = load_calibration(Path(calibration))
        cal.check_vocabulary(vocabulary, f"--calibration {calibration}")
        return params_from(cal), cal.describe()
    default = shipped(asr)
    if default is None:
        return ObservationParams(), ASSUMED_TEXT
    default.check_vocabulary(vocabulary, "the shipped calibration (give --calibration FILE)")
    return params_from(default), default.describe()


def channel_text(input_mode: InputMode) -> str:
    """How the channel of typed input is said at start-up (speech: `speech_channel`)."""
    return TYPED_TEXT if input_mode.typed else ASSUMED_TEXT


ASSUMED_TEXT = "assumed (70 % of heard values right, 85 % of yes/no)"
TYPED_TEXT = "typed (assumed: 99 % of values, 99.9 % of yes/no)"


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
