"""The live view and the recorder on foxglove-sdk (the only module that imports foxglove).

`FoxgloveView` owns one `foxglove.Context` with up to two sinks: a live WebSocket server
(subprotocol ``foxglove.sdk.v1``, for Foxglove and compatible viewers) and an MCAP writer.
Each bus sample it is given goes out twice: as sent, on a JSON channel named by its key
(``krr/robot1/pose``; the recording's lossless copy, which `replay` puts back on the bus), and
as the typed view channels below, in the SDK's well-known types where one fits:

============== ============================ ===============================================
topic          type                         from
============== ============================ ===============================================
/map           SceneUpdate                  the map file: walls, doors, shop, rooms, blocking
                                            areas shaded by blocking rate, names
/walkers       SceneUpdate                  sim/walkers (blocked areas lit)
/tf            FrameTransforms              pose (map->base_link), sim/truth (map->truth)
/pose          PoseInFrame                  pose (the EKF estimate)
/ekf           Odometry                     pose, with its covariance
/truth         PoseInFrame                  sim/truth
/scan          LaserScan (frame base_link)  sim/scan
/nav/goal      PoseInFrame                  nav/goal (the goal region's anchor)
/nav/result    JSON                         nav/result
/belief        JSON (`scene.BELIEF_SCHEMA`) belief: top1, entropy, best and all marginals
/log           Log                          dialog, task, knowledge, nav, request events
============== ============================ ===============================================

The raw channels go to the MCAP file only (the live server filters them out); the typed
channels go to both. Header timestamps are the time the sample was received (the log time),
so a viewer lines transforms and scans up on one clock, live and from a recording alike.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import foxglove
from foxglove import channels as ch
from foxglove import messages as fm
from foxglove.mcap import MCAPWriteOptions

from assistant.watch import scene
from assistant.watch.scene import RAW
from bus.codec import to_json_obj
from bus.errors import ConfigError
from bus.keys import SUFFIX_TYPES
from bus.messages import Belief, Message, NavGoal, NavResult, Pose, Scan, Truth, Walkers
from sim_world.office_map import OfficeMap

CHUNK_BYTES = 256 * 1024
"""Target uncompressed MCAP chunk size: a recorder killed outright loses at most the chunk in
progress (`FoxgloveView.flush` also closes a chunk on a timer)."""

_LEVELS = {"info": fm.LogLevel.Info, "warning": fm.LogLevel.Warning, "error": fm.LogLevel.Error}


def _stamp(ns: int) -> fm.Timestamp:
    return fm.Timestamp(ns // 1_000_000_000, ns % 1_000_000_000)


def _pose(x: float, y: float, z: float, theta: float) -> fm.Pose:
    qx, qy, qz, qw = scene.yaw_quaternion(theta)
    return fm.Pose(position=fm.Vector3(x=x, y=y, z=z),
                   orientation=fm.Quaternion(x=qx, y=qy, z=qz, w=qw))


def _color(rgba: scene.RGBA) -> fm.Color:
    return fm.Color(r=rgba[0], g=rgba[1], b=rgba[2], a=rgba[3])


def _is_view_channel(channel: foxglove.ChannelDescriptor) -> bool:
    return RAW not in channel.metadata


class FoxgloveView:
    """Typed view channels and raw bus channels on a live server and/or an MCAP file.

    Raises (from the constructor):
        ConfigError: The port is taken or the recording cannot be created (one line).
    """

    def __init__(self, office: OfficeMap, *, serve: bool = False, host: str = "127.0.0.1",
                 port: int = 8765, record: Path | None = None, name: str = "krr-assistant"
                 ) -> None:
        self.office = office
        self.context = foxglove.Context()
        self.server: Any = None
        self.writer: Any = None
        if serve:
            try:
                self.server = foxglove.start_server(
                    name=name, host=host, port=port, context=self.context,
                    channel_filter=_is_view_channel)
            except RuntimeError as exc:
                reason = "in use" if "in use" in str(exc) else str(exc).split(": ", 1)[-1]
                raise ConfigError(f"cannot serve the live view on {host}:{port}: {reason}"
                                  ) from None
        if record is not None:
            try:
                self.writer = foxglove.open_mcap(
                    record, allow_overwrite=True, context=self.context,
                    writer_options=MCAPWriteOptions(chunk_size=CHUNK_BYTES, compression_threads=0))
            except (RuntimeError, OSError) as exc:
                self.close()
                raise ConfigError(f"cannot record to {record}: {exc}") from None
        c = self.context
        self._map = ch.SceneUpdateChannel("/map", context=c)
        self._walkers = ch.SceneUpdateChannel("/walkers", context=c)
        self._tf = ch.FrameTransformsChannel("/tf", context=c)
        self._pose = ch.PoseInFrameChannel("/pose", context=c)
        self._ekf = ch.OdometryChannel("/ekf", context=c)
        self._truth = ch.PoseInFrameChannel("/truth", context=c)
        self._scan = ch.LaserScanChannel("/scan", context=c)
        self._goal = ch.PoseInFrameChannel("/nav/goal", context=c)
        self._result = foxglove.Channel("/nav/result", message_encoding="json", context=c)
        self._belief = foxglove.Channel("/belief", schema=scene.BELIEF_SCHEMA, context=c)
        self._log = ch.LogChannel("/log", context=c)
        self._raw: dict[str, foxglove.Channel] = {}
        self._map_update = self._build_map()
        self._blocking = [b for b in scene.map_boxes(office) if b.kind == "blocking"]

    @property
    def topics(self) -> tuple[str, ...]:
        """The typed view channels' topics (the module docstring's table)."""
        return tuple(c.topic() for c in (
            self._map, self._walkers, self._tf, self._pose, self._ekf, self._truth, self._scan,
            self._goal, self._result, self._belief, self._log))

    @property
    def port(self) -> int | None:
        """The live server's port (None without one)."""
        return None if self.server is None else int(self.server.port)

    # --- what the bridge calls ---------------------------------------------------------------

    def raw(self, key: str, payload: bytes, log_time: int) -> None:
        """Log one bus sample exactly as sent, on the channel named by its key."""
        channel = self._raw.get(key)
        if channel is None:
            suffix = key.split("/", 2)[-1]
            schema_type = SUFFIX_TYPES.get(suffix)
            schema_name = getattr(schema_type, "SCHEMA", "krr.unknown")
            channel = foxglove.Channel(
                key, message_encoding="json", context=self.context, metadata={RAW: suffix},
                schema=foxglove.Schema(name=schema_name, encoding="jsonschema", data=b""))
            self._raw[key] = channel
        channel.log(payload, log_time=log_time)

    def message(self, msg: Message, log_time: int) -> None:
        """Log the typed view of one decoded message (messages without a view are skipped)."""
        t = _stamp(log_time)
        if isinstance(msg, Pose):
            pose = _pose(msg.x, msg.y, 0.0, msg.theta)
            self._tf_log(scene.ROBOT_FRAME, msg.x, msg.y, msg.theta, t, log_time)
            self._pose.log(fm.PoseInFrame(timestamp=t, frame_id=scene.MAP_FRAME, pose=pose),
                           log_time=log_time)
            self._ekf.log(fm.Odometry(timestamp=t, frame_id=scene.MAP_FRAME,
                                      body_frame_id=scene.ROBOT_FRAME, pose=pose,
                                      pose_covariance=scene.covariance_6x6(msg.covariance)),
                          log_time=log_time)
        elif isinstance(msg, Truth):
            self._tf_log(scene.TRUTH_FRAME, msg.x, msg.y, msg.theta, t, log_time)
            self._truth.log(fm.PoseInFrame(timestamp=t, frame_id=scene.MAP_FRAME,
                                           pose=_pose(msg.x, msg.y, 0.0, msg.theta)),
                            log_time=log_time)
        elif isinstance(msg, Scan):
            n = len(msg.ranges)
            self._scan.log(fm.LaserScan(
                timestamp=t, frame_id=scene.ROBOT_FRAME, pose=_pose(0.0, 0.0, 0.3, 0.0),
                start_angle=msg.angle_min,
                end_angle=msg.angle_min + msg.angle_increment * max(n - 1, 0),
                ranges=list(msg.ranges)), log_time=log_time)
        elif isinstance(msg, Walkers):
            self._walkers.log(self._walkers_update(msg, t), log_time=log_time)
        elif isinstance(msg, Belief):
            self._belief.log(json.dumps(scene.belief_doc(msg)).encode(), log_time=log_time)
        if isinstance(msg, NavGoal):
            self._goal_log(msg, t, log_time)
        elif isinstance(msg, NavResult):
            self._result.log(json.dumps(to_json_obj(msg)).encode(), log_time=log_time)
        line = scene.log_line(msg)
        if line is not None:
            self._log.log(fm.Log(timestamp=t, level=_LEVELS[line.level], name=line.name,
                                 message=line.text), log_time=log_time)

    def show_map(self, log_time: int) -> None:
        """Log the map scene (again and again, so late viewers and cut recordings have it)."""
        self._map.log(self._map_update, log_time=log_time)

    def flush(self) -> None:
        """Close the MCAP chunk in progress, so a recorder killed later keeps it."""
        if self.writer is not None:
            self.writer.flush()

    def close(self) -> None:
        """Finish the recording (summary and footer) and stop the server (idempotent)."""
        writer, self.writer = self.writer, None
        if writer is not None:
            writer.close()
        server, self.server = self.server, None
        if server is not None:
            server.stop()

    # --- building messages -------------------------------------------------------------------

    def _tf_log(self, child: str, x: float, y: float, theta: float, t: fm.Timestamp,
                log_time: int) -> None:
        qx, qy, qz, qw = scene.yaw_quaternion(theta)
        tf = fm.FrameTransform(timestamp=t, parent_frame_id=scene.MAP_FRAME,
                               child_frame_id=child, translation=fm.Vector3(x=x, y=y, z=0.0),
                               rotation=fm.Quaternion(x=qx, y=qy, z=qz, w=qw))
        self._tf.log(fm.FrameTransforms(transforms=[tf]), log_time=log_time)

    def _goal_log(self, msg: NavGoal, t: fm.Timestamp, log_time: int) -> None:
        cell = msg.cell
        if cell is None and msg.goal in self.office.region_names:
            cell = self.office.region(msg.goal).anchor
        if cell is None:
            return
        x, y = self.office.cell_center(cell)
        self._goal.log(fm.PoseInFrame(timestamp=t, frame_id=scene.MAP_FRAME,
                                      pose=_pose(x, y, 0.0, 0.0)), log_time=log_time)

    def _build_map(self) -> fm.SceneUpdate:
        cubes = [fm.CubePrimitive(pose=_pose(*b.center, 0.0),
                                  size=fm.Vector3(x=b.size[0], y=b.size[1], z=b.size[2]),
                                  color=_color(b.rgba))
                 for b in scene.map_boxes(self.office)]
        texts = [fm.TextPrimitive(pose=_pose(*label.position, 0.0), billboard=True,
                                  font_size=14.0, scale_invariant=True,
                                  color=fm.Color(r=1.0, g=1.0, b=1.0, a=1.0), text=label.text)
                 for label in scene.map_labels(self.office)]
        entity = fm.SceneEntity(frame_id=scene.MAP_FRAME, id="office", cubes=cubes, texts=texts,
                                metadata=[fm.KeyValuePair(key="map", value=self.office.name)])
        return fm.SceneUpdate(entities=[entity])

    def _walkers_update(self, msg: Walkers, t: fm.Timestamp) -> fm.SceneUpdate:
        spheres = [fm.SpherePrimitive(pose=_pose(x, y, 0.5, 0.0),
                                      size=fm.Vector3(x=0.4, y=0.4, z=1.0),
                                      color=fm.Color(r=1.0, g=0.5, b=0.1, a=1.0))
                   for x, y in msg.positions]
        lit = [b for b in self._blocking if b.name in msg.blocked]
        cubes = [fm.CubePrimitive(pose=_pose(b.center[0], b.center[1], 0.05, 0.0),
                                  size=fm.Vector3(x=b.size[0], y=b.size[1], z=0.03),
                                  color=fm.Color(r=1.0, g=0.0, b=0.0, a=0.8)) for b in lit]
        return fm.SceneUpdate(entities=[fm.SceneEntity(
            timestamp=t, frame_id=scene.MAP_FRAME, id="walkers", spheres=spheres, cubes=cubes)])
