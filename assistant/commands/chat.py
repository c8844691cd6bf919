"""`krr-assistant chat`: a typed conversation with the POMDP dialog manager on stdin/stdout."""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from collections.abc import Callable
from dataclasses import dataclass
from typing import IO, Any, TypeVar

import numpy as np

from assistant.bars import bar
from assistant.dialog.belief import BeliefSummary
from assistant.dialog.kb_model import delivery_success_matrix, model_from_kb
from assistant.dialog.manager import DialogManager
from assistant.dialog.policy import compute_policy
from assistant.dialog.pomdp import TYPED, DialogModel, ObservationParams
from assistant.dialog.protocols import Policy
from assistant.seeds import Streams
from assistant.settings import CommonSettings, DialogKind, add_common_options, add_dialog_option
from bus.errors import BadInputError, KnowledgeError

#: P^N used for T^D only when the knowledge base cannot give navigation success yet.
ASSUMED_NAV_SUCCESS = 0.8

SHOWN = 8
"""Values of a slot listed in ``--verbose`` beliefs (a building has 50 people)."""

BAR = 20
"""Glyphs of the bar of each slot's most likely value in ``--verbose`` beliefs."""

_M = TypeVar("_M")


def add_parser(sub: Any) -> None:
    """Register `chat` on the top-level sub-parsers."""
    p = sub.add_parser(
        "chat",
        help="talk with the dialog manager by typing (a request, then answers to its questions)",
        description="A text conversation with the POMDP dialog manager on the default knowledge "
        "base: type a request (\"a coke for bob to office two\") and answer the robot's "
        "questions. Unknown words and empty lines count as 'not understood'. End with EOF "
        "(Ctrl-D).",
    )
    p.add_argument("--verbose", "-v", action="store_true",
                   help="show the belief (marginals per slot, top requests) after each turn")
    p.add_argument("--once", action="store_true",
                   help="stop after one delivery request instead of starting over")
    p.add_argument("--points", type=int, default=250, metavar="N",
                   help="belief points of the policy solver per round (fewer: faster start, "
                   "coarser policy; default: %(default)s)")
    p.add_argument("--accuracy", type=float, default=TYPED.value_accuracy,
                   metavar="P", help="share of heard slot values the robot assumes right "
                   "(default: %(default)s, a person typing; the speech recogniser's is "
                   f"{ObservationParams().value_accuracy})")
    p.add_argument("--calibration", metavar="FILE",
                   help="talk through a measured speech channel (speech-eval --calibrate) "
                        "instead of the typed one; overrides --accuracy")
    add_dialog_option(p)
    add_common_options(p)
    p.set_defaults(func=run)


@dataclass(frozen=True, slots=True)
class ChatSettings:
    """What `chat` is told, validated once from the command line."""

    common: CommonSettings
    """The options every command takes."""
    verbose: bool
    """Show the belief (marginals per slot, top requests) after each turn."""
    once: bool
    """Stop after one delivery request instead of starting over."""
    points: int
    """Belief points of the policy solver per round (at least 10)."""
    accuracy: float
    """Share of heard slot values the robot assumes right, in (0, 1]."""
    dialog: DialogKind = DialogKind.AUTO
    """Which dialog manager plans (``--dialog``; auto: by the number of requests)."""

    @classmethod
    def from_args(cls, args: argparse.Namespace) -> ChatSettings:
        """The settings of the parsed command line of `chat`.

        Raises:
            BadInputError: A value out of range (one line naming the option).
        """
        common = CommonSettings.from_args(args)
        if not 0.0 < args.accuracy <= 1.0:
            raise BadInputError(f"--accuracy must be in (0, 1], not {args.accuracy}")
        if args.points < 10:
            raise BadInputError(f"--points must be at least 10, not {args.points}")
        return cls(common=common, verbose=bool(args.verbose), once=bool(args.once),
                   points=int(args.points), accuracy=float(args.accuracy),
                   dialog=DialogKind.from_arg(getattr(args, "dialog", "auto")))


def _belief_lines(s: BeliefSummary) -> list[str]:
    lines = [f"  belief after turn {s.turn} (entropy {s.entropy:.2f} bits):"]
    for slot, marg in s.marginals.items():
        best = sorted(marg.items(), key=lambda kv: -kv[1])
        head = f"{best[0][0]} {best[0][1]:.2f} {bar(best[0][1], BAR)}"
        rest = "  ".join(f"{v} {p:.2f}" for v, p in best[1:SHOWN])
        if len(best) > SHOWN:
            rest += f"  (+{len(best) - SHOWN} more)"
        lines.append(f"    {slot:<6} {head}  | {rest}")
    top = ", ".join(f"<{r[0]},{r[1]},{r[2]}> {p:.2f}" for r, p in s.top)
    lines.append(f"    top    {top}")
    return lines


def _emit(out: IO[str], as_json: bool, event: dict[str, Any], text: str) -> None:
    out.write((json.dumps(event) if as_json else text) + "\n")
    out.flush()


def _learned_or_assumed(kb: Any, learned: Callable[[], _M], assumed: Callable[[], _M]
                        ) -> tuple[_M, str]:
    """`learned()` once the knowledge base has learned (else or on KnowledgeError `assumed()`).

    Returns the model and the note saying how its navigation success (T^D) came.
    """
    if kb.version > 0:  # T^D from learned pr-atoms; before any learning it means nothing
        try:
            return learned(), f"navigation success learned (knowledge base v{kb.version})"
        except KnowledgeError:
            pass
    return assumed(), (f"navigation success assumed {ASSUMED_NAV_SUCCESS} everywhere (nothing "
                       "learned yet; run `krr-assistant learn`)")


def _flat_policy(kb: Any, office: Any, params: ObservationParams, chat: ChatSettings
                 ) -> tuple[Policy, str]:
    """The flat POMDP's policy (`run`'s model once something is learned) and how T^D came."""
    from assistant.runtime.wiring import dialog_model

    def assumed() -> DialogModel:
        td = delivery_success_matrix(kb.requests(), lambda s, g: ASSUMED_NAV_SUCCESS)
        return model_from_kb(kb, params, delivery_success=td)

    # the same model `run` talks with
    model, note = _learned_or_assumed(kb, lambda: dialog_model(kb, office, params), assumed)
    seed = Streams.from_seed(chat.common.seed).policy
    policy = compute_policy(model, np.random.default_rng(seed), n_points=chat.points,
                            refine_points=chat.points, probe_points=0, partial_openings=True)
    return policy, note


def _scaled_policy(kb: Any, office: Any, params: ObservationParams, seed: int
                   ) -> tuple[Policy, str]:
    """The summary-space policy on the same knowledge (`wiring.scaled_dialog_model`)."""
    from assistant.dialog.scaled import solve
    from assistant.runtime.wiring import scaled_dialog_model

    space, note = _learned_or_assumed(
        kb, lambda: scaled_dialog_model(kb, office, params),
        lambda: scaled_dialog_model(kb, office, params, ASSUMED_NAV_SUCCESS))
    rng = np.random.default_rng(Streams.from_seed(seed).policy)
    return solve(space, space, rng), note


def run(args: argparse.Namespace) -> int:
    """Load the knowledge base, solve the dialog policy and talk until EOF."""
    from reasoning.kb import KnowledgeBase
    from sim_world.office_map import load_map
    from speech.text_recognizer import TextRecognizer

    chat = ChatSettings.from_args(args)
    settings = chat.common
    params = dataclasses.replace(TYPED, value_accuracy=chat.accuracy)
    office = load_map(settings.map_path)
    kb = KnowledgeBase.load(office, settings.kb_paths, settings.state_dir)
    if getattr(args, "calibration", None):
        from assistant.runtime.wiring import speech_channel

        params, _ = speech_channel(args.calibration, "text", kb.vocabulary)
    kind = chat.dialog.resolve(len(kb.requests()))
    policy, note = (_scaled_policy(kb, office, params, settings.seed)
                    if kind is DialogKind.SCALED
                    else _flat_policy(kb, office, params, chat))
    model = policy.model
    recognizer = TextRecognizer(kb.vocabulary)
    out, inp = sys.stdout, sys.stdin
    as_json = settings.json
    _emit(out, as_json, {"event": "start", "requests": model.n, "kb_version": kb.version,
                         "dialog": kind.value, "note": note},
          f"[{kind.value} dialog over {model.n} requests; {note}; end with EOF]")
    while True:
        dm = DialogManager(policy)
        action = dm.start()
        while not action.is_serve:
            _emit(out, as_json, {"event": "robot", "text": action.text,
                                 "action": action.kind.value}, f"robot: {action.text}")
            if not as_json:
                out.write("you: ")
                out.flush()
            line = inp.readline()
            if not line:
                if not as_json:
                    out.write("\n")
                _emit(out, as_json, {"event": "end"}, "bye")
                return 0
            if not as_json and not inp.isatty():
                out.write(line.rstrip("\n") + "\n")  # echo piped input so the log reads well
            assert action.expectation is not None
            rec = recognizer.recognize(line.rstrip("\n"), action.expectation)
            action = dm.step(rec.observation)
            s = dm.summary()
            _emit(out, as_json, {"event": "heard", "text": rec.text,
                                 "observation": rec.observation.kind.value,
                                 "slots": dict(rec.observation.slots),
                                 "belief": s.to_dict()},
                  "\n".join(_belief_lines(s)) if chat.verbose else
                  f"  (heard: {rec.observation.kind.value}"
                  + (f" {dict(rec.observation.slots)})" if rec.observation.slots else ")"))
        request = action.request or model.requests[0]
        _emit(out, as_json, {"event": "serve", "text": action.text,
                             "request": dict(zip(("item", "room", "person"), request,
                                                 strict=True)),
                             "questions": dm.questions, "qa_cost": dm.qa_cost,
                             "truncated": action.truncated},
              f"robot: {action.text}  [{dm.questions} questions, QA cost {dm.qa_cost:.1f}"
              + (", turn limit" if action.truncated else "") + "]")
        if chat.once:
            return 0
