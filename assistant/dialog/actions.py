"""What the dialog manager does next: a question (with its sentence and grammar) or a serve."""

from __future__ import annotations

import enum
from collections.abc import Mapping
from dataclasses import dataclass

from assistant.dialog.pomdp import ActionKind
from assistant.dialog.protocols import RequestSpace
from speech.phrases import PhraseIndex, item_phrase, say
from speech.protocols import Expectation, PromptKind


class DialogActionKind(enum.Enum):
    """The opening request, a general question, a confirmation, or serving."""

    REQUEST = "request"
    ASK = "ask"
    CONFIRM = "confirm"
    SERVE = "serve"


@dataclass(frozen=True, slots=True)
class DialogAction:
    """One robot action of a dialog.

    `text` is the sentence the robot says (the dialog owns the wording; speech only speaks
    it); `expectation` tells the recogniser what grammar to listen with (None when serving).
    """

    kind: DialogActionKind
    text: str
    expectation: Expectation | None
    index: int = -1
    """The POMDP action index (-1 for the opening request)."""
    slot: str | None = None
    value: str | None = None
    request: tuple[str, str, str] | None = None
    """SERVE: the request served (item, room, person)."""
    cost: float = 0.0
    """The question's cost (0 for the opening and for serving)."""
    truncated: bool = False
    """SERVE forced by the turn limit (truncation, not the policy's choice)."""

    @property
    def is_serve(self) -> bool:
        """The dialog ends with this action."""
        return self.kind is DialogActionKind.SERVE


GREETING = "How can I help you?"

_ASK_TEXT = {
    "item": "Which item is it?",
    "room": "Which room should I deliver it to?",
    "person": "Who is it for?",
}


def _name(slot: str, value: str) -> str:
    spoken = say(slot, value)
    return spoken.title() if slot == "person" else spoken


def confirm_text(slot: str, value: str) -> str:
    """The confirming question for one value ("Should I deliver a coke?")."""
    if slot == "item":
        return f"Should I deliver {item_phrase(value)}?"
    if slot == "room":
        return f"Should I deliver it to {_name(slot, value)}?"
    if slot == "person":
        return f"Is this delivery for {_name(slot, value)}?"
    return f"Is the {slot} {say(slot, value)}?"


def serve_text(request: tuple[str, str, str]) -> str:
    """What the robot says when it sets off ("I will deliver a coke to room two for Bob.")."""
    item, room, person = request
    return (f"I will deliver {item_phrase(item)} to {_name('room', room)} "
            f"for {_name('person', person)}.")


def opening() -> DialogAction:
    """The opening "How can I help you?" (listens for a whole request sentence)."""
    return DialogAction(DialogActionKind.REQUEST, GREETING, Expectation(PromptKind.REQUEST))


def from_index(model: RequestSpace, index: int, truncated: bool = False) -> DialogAction:
    """The `DialogAction` of POMDP action `index` of `model`."""
    spec = model.actions[index]
    if spec.kind is ActionKind.ASK:
        slot = spec.slot or ""
        return DialogAction(DialogActionKind.ASK, _ASK_TEXT.get(slot, f"Which {slot} is it?"),
                            Expectation(PromptKind.ASK_SLOT, slot=slot), index, slot=slot,
                            cost=model.ask_cost)
    if spec.kind is ActionKind.CONFIRM:
        slot, value = spec.slot or "", spec.value or ""
        return DialogAction(DialogActionKind.CONFIRM, confirm_text(slot, value),
                            Expectation(PromptKind.CONFIRM, slot=slot, value=value), index,
                            slot=slot, value=value, cost=model.confirm_cost)
    req = model.requests[spec.request]
    return DialogAction(DialogActionKind.SERVE, serve_text(req), None, index, request=req,
                        truncated=truncated)


def truthful_typed_answer(question: str, truth: Mapping[str, str], index: PhraseIndex) -> str:
    """What a truthful person types to one of the robot's questions (`truth`: slot -> value).

    A general question gets the value's spoken form ("room two"); any other question (a
    confirmation, "Here is ... Is that right?") gets "yes" when every value it names is true,
    else "no". For test people and benchmarks that read the robot's lines.
    """
    for slot, text in _ASK_TEXT.items():
        if question == text:
            return say(slot, truth[slot])
    named = index.parse(question)
    right = bool(named) and all(truth.get(k) == v for k, v in named.items())
    return "yes" if right else "no"
