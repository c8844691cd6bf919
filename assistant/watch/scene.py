"""What the live view draws, as plain data: map boxes, pose geometry, belief documents, log lines.

Pure functions of the map and of bus messages, so they are unit-tested without a viewer; the
one module that imports foxglove-sdk (`assistant.watch.foxglove_view`) turns these into the
SDK's well-known messages. Frames: ``map`` is the world (metres, the map's x and y, z up),
``base_link`` the robot as the EKF estimates it, ``truth`` the robot where the simulator has it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from bus.messages import (
    Belief,
    DeliveryRequest,
    DialogTurn,
    ErrorReply,
    KnowledgeUpdate,
    Message,
    NavGoal,
    NavResult,
    NavStatus,
    Request,
    TaskEvent,
    TaskState,
)
from sim_world.map_model import Rect, rectangles
from sim_world.office_map import OfficeMap

MAP_FRAME = "map"
"""The world frame."""
ROBOT_FRAME = "base_link"
"""The robot as localised (EKF): the lidar is drawn in it."""
TRUTH_FRAME = "truth"
"""The robot where the simulator has it (evaluation only)."""

RAW = "krr.raw"
"""Channel metadata key marking a recording's raw bus channel (value: the key's suffix)."""

WALL_HEIGHT = 1.0
"""Metres; the pybullet world's walls are as high."""
FLOOR = 0.02
"""Metres: the thickness of a floor patch (rooms, shop, doors, blocking areas)."""

RGBA = tuple[float, float, float, float]

WALL: RGBA = (0.55, 0.55, 0.6, 1.0)
DOOR: RGBA = (0.95, 0.75, 0.2, 0.9)
ROOM: RGBA = (0.3, 0.55, 0.95, 0.25)
SHOP_RGBA: RGBA = (0.2, 0.8, 0.35, 0.35)


def blocking_rgba(rate: float) -> RGBA:
    """Red, more opaque the higher the blocking rate (0 -> faint, 1 -> nearly solid)."""
    return (0.9, 0.15, 0.1, 0.1 + 0.7 * min(max(rate, 0.0), 1.0))


@dataclass(frozen=True, slots=True)
class Box:
    """An axis-aligned box in the map frame."""

    kind: str
    """"wall", "door", "room", "shop" or "blocking"."""
    name: str
    """The region's or area's name ("" for walls and doors)."""
    center: tuple[float, float, float]
    """Metres."""
    size: tuple[float, float, float]
    """Metres."""
    rgba: RGBA
    """Colour, each component in [0, 1]."""


@dataclass(frozen=True, slots=True)
class Label:
    """A text label floating above a point of the map frame."""

    text: str
    position: tuple[float, float, float]
    """Metres."""


def _box(kind: str, name: str, rect: Rect, cell: float, height: float, z0: float,
         rgba: RGBA) -> Box:
    x0, y0, x1, y1 = rect
    return Box(kind, name,
               ((x0 + x1 + 1) * cell / 2, (y0 + y1 + 1) * cell / 2, z0 + height / 2),
               ((x1 - x0 + 1) * cell, (y1 - y0 + 1) * cell, height), rgba)


def _cells_rects(office: OfficeMap, cells: frozenset[tuple[int, int]]) -> list[Rect]:
    mask = np.zeros((office.height, office.width), bool)
    for x, y in cells:
        mask[y, x] = True
    return rectangles(mask)


def _centroid(office: OfficeMap, cells: frozenset[tuple[int, int]]) -> tuple[float, float]:
    xs = [x for x, _ in cells]
    ys = [y for _, y in cells]
    s = office.cell_size
    return ((sum(xs) / len(xs) + 0.5) * s, (sum(ys) / len(ys) + 0.5) * s)


def map_boxes(office: OfficeMap) -> list[Box]:
    """The office as boxes: walls (doors cut out), doors, the shop, rooms, blocking areas.

    Blocking areas are shaded by their blocking rate (`blocking_rgba`).
    """
    s = office.cell_size
    boxes = [_box("wall", "", r, s, WALL_HEIGHT, 0.0, WALL) for r in office.wall_boxes()]
    boxes += [_box("door", "", r, s, FLOOR, 0.0, DOOR) for r in office.doors]
    boxes += [_box("shop", office.shop.name, r, s, FLOOR, 0.0, SHOP_RGBA)
              for r in _cells_rects(office, office.shop.cells)]
    for name, room in office.rooms.items():
        boxes += [_box("room", name, r, s, FLOOR, 0.0, ROOM)
                  for r in _cells_rects(office, room.cells)]
    for ba in office.blocking_areas:
        boxes += [_box("blocking", ba.name, r, s, FLOOR, FLOOR, blocking_rgba(ba.blocking_rate))
                  for r in _cells_rects(office, ba.cells)]
    return boxes


def map_labels(office: OfficeMap) -> list[Label]:
    """The names of the shop, the rooms and the blocking areas (with their rates)."""
    z = WALL_HEIGHT + 0.3
    labels = [Label(name, (*_centroid(office, office.region(name).cells), z))
              for name in office.region_names]
    labels += [Label(f"{ba.name} br={ba.blocking_rate:.2f} ({ba.walkers} walkers)",
                     (*_centroid(office, ba.cells), z))
               for ba in office.blocking_areas]
    return labels


def yaw_quaternion(theta: float) -> tuple[float, float, float, float]:
    """(x, y, z, w) of a rotation by ``theta`` radians about +z."""
    return (0.0, 0.0, math.sin(theta / 2), math.cos(theta / 2))


def covariance_6x6(cov3: tuple[float, ...]) -> list[float]:
    """A row-major 6x6 pose covariance over (x, y, z, roll, pitch, yaw) from a 3x3.

    The 3x3 is over (x, y, theta); z, roll and pitch are exactly known (zero).
    """
    out = [0.0] * 36
    index = (0, 1, 5)
    for i in range(3):
        for j in range(3):
            out[index[i] * 6 + index[j]] = float(cov3[i * 3 + j])
    return out


def belief_doc(msg: Belief) -> dict[str, object]:
    """The belief as a JSON document a plot panel can draw.

    ``top1`` is the most probable request's probability; ``best.<slot>`` the largest marginal
    of each slot; ``marginals.<slot>.<value>`` each marginal; ``top`` the joint requests.
    """
    best = {slot: max(values.values(), default=0.0) for slot, values in msg.marginals.items()}
    return {
        "task_id": msg.task_id,
        "turn": msg.turn,
        "entropy": msg.entropy,
        "top1": msg.top[0].probability if msg.top else 0.0,
        "best": best,
        "marginals": {slot: dict(values) for slot, values in msg.marginals.items()},
        "top": [{"request": f"{r.request.item}/{r.request.room}/{r.request.person}",
                 "probability": r.probability} for r in msg.top],
    }


BELIEF_SLOTS: tuple[str, ...] = Request._fields
"""The slots of a request (item, room, person), named in `BELIEF_SCHEMA`."""

BELIEF_SCHEMA: dict[str, object] = {
    "type": "object",
    "properties": {
        "task_id": {"type": "string"},
        "turn": {"type": "integer"},
        "entropy": {"type": "number", "description": "bits"},
        "top1": {"type": "number"},
        "best": {"type": "object",
                 "properties": {slot: {"type": "number"} for slot in BELIEF_SLOTS}},
        "marginals": {"type": "object", "properties": {
            slot: {"type": "object", "properties": {}, "additionalProperties": {"type": "number"}}
            for slot in BELIEF_SLOTS}},
        "top": {"type": "array", "items": {"type": "object", "properties": {
            "request": {"type": "string"}, "probability": {"type": "number"}}}},
    },
}
"""JSON schema of `belief_doc`. Every object names its ``properties`` (the values of a slot are
open, ``additionalProperties``): Foxglove Studio 1.48 (and viewers built on it) reject a
channel whose schema has an object without them ("Failed to parse channel schema")."""


@dataclass(frozen=True, slots=True)
class LogLine:
    """One line for a viewer's log panel."""

    level: str
    """"info", "warning" or "error"."""
    name: str
    """Where it comes from: "dialog", "task", "knowledge", "nav", "request"."""
    text: str


def log_line(msg: Message) -> LogLine | None:
    """The log line of an event message (None for sensor streams, drawn elsewhere)."""
    if isinstance(msg, DialogTurn):
        heard = f'"{msg.heard}"' if msg.heard else "(nothing)"
        said = f' robot: "{msg.utterance}"' if msg.utterance else ""
        return LogLine("info", "dialog", f"{msg.task_id} turn {msg.turn}: heard {heard} "
                       f"({msg.confidence:.2f}, {msg.observation}) -> {msg.action}{said}")
    if isinstance(msg, TaskEvent):
        req = f" {msg.request.item}/{msg.request.room}/{msg.request.person}" if msg.request else ""
        outcome = "" if msg.outcome is None else f" outcome={msg.outcome.value}"
        note = f" - {msg.message}" if msg.message else ""
        level = "warning" if msg.state in (TaskState.FAILED, TaskState.INTERRUPTED) else "info"
        return LogLine(level, "task", f"{msg.task_id} {msg.state.value}{req} "
                       f"{msg.progress:.0%}{outcome}{note}")
    if isinstance(msg, KnowledgeUpdate):
        rates = ", ".join(f"{r.area} {r.success_rate:.2f} (n={r.trials})" for r in msg.rates[:6])
        return LogLine("info", "knowledge", f"v{msg.version}: {rates or 'no rates'}; "
                       f"episodes {msg.episodes}" + (f" - {msg.message}" if msg.message else ""))
    if isinstance(msg, NavGoal):
        cell = "" if msg.cell is None else f" {msg.cell}"
        return LogLine("info", "nav", f"goal {msg.task_id} -> {msg.goal or 'cell'}{cell}")
    if isinstance(msg, NavResult):
        level = "info" if msg.status is NavStatus.SUCCEEDED else "warning"
        return LogLine(level, "nav", f"result {msg.task_id} {msg.status.value} "
                       f"steps={msg.steps} cost={msg.cost:.1f}"
                       + (f" - {msg.message}" if msg.message else ""))
    if isinstance(msg, DeliveryRequest):
        return LogLine("info", "request", f'"{msg.text}"'
                       + (f" from {msg.sender}" if msg.sender else ""))
    if isinstance(msg, ErrorReply):
        return LogLine("error", "request", f"about {msg.about}: {msg.message}")
    return None
