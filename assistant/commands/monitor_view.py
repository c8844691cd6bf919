"""`monitor`'s viewing modes: the Foxglove live view, the own-key MCAP and the rosbag2 recorders.

Any of the three runs alone or beside the others on one bus session until Ctrl-C, SIGTERM,
``--duration`` or (for the rosbag2) ``--count``; each recording is closed however it stops,
and the closing line (``--json``: a ``stopped`` object) says what each one wrote.
"""

from __future__ import annotations

import asyncio
import json
import sys
import time

from assistant.commands import stop_on_signals
from assistant.commands.monitor import MonitorSettings
from assistant.watch.bridge import BridgeStats, bridge
from assistant.watch.foxglove_view import FoxgloveView
from assistant.watch.ros2_recorder import Ros2BagRecorder, Ros2RecordStats
from bus.config import ZenohConfig
from bus.zenoh_transport import ZenohTransport
from sim_world.office_map import load_map


def run_view(settings: MonitorSettings, config: ZenohConfig) -> int:
    """Serve the live view and/or record until Ctrl-C, SIGTERM or --duration."""
    view = None
    if settings.view:
        view = FoxgloveView(load_map(settings.common.map_path), serve=settings.foxglove,
                            host=settings.host, port=settings.port, record=settings.record)
    try:
        stats, bag = asyncio.run(_view_main(config, settings, view))
    finally:
        if view is not None:
            view.close()
    if settings.common.json:
        doc: dict[str, object] = {"event": "stopped", "samples": stats.samples, "bad": stats.bad,
                                  "dropped": stats.dropped, "counts": stats.counts,
                                  "record": None if settings.record is None
                                  else str(settings.record)}
        if bag is not None:
            doc["ros2"] = {"record": str(settings.record_ros2), **bag.as_json()}
        print(json.dumps(doc), flush=True)
    else:
        if view is not None:
            where = f" to {settings.record}" if settings.record else ""
            print(f"monitor: {stats.samples} samples on {len(stats.counts)} keys{where}"
                  + (f", {stats.dropped} DROPPED" if stats.dropped else ""), file=sys.stderr)
        if bag is not None:
            skipped = sum(bag.skipped.values())
            print(f"monitor: {bag.messages} ROS 2 messages on {len(bag.counts)} topics to "
                  f"{settings.record_ros2}"
                  + (f", {skipped} skipped" if skipped else "")
                  + (f", {bag.dropped} DROPPED" if bag.dropped else ""), file=sys.stderr)
    return 0


async def _view_main(config: ZenohConfig, settings: MonitorSettings, view: FoxgloveView | None
                     ) -> tuple[BridgeStats, Ros2RecordStats | None]:
    stop = stop_on_signals()

    def ready() -> None:
        parts = []
        if view is not None and view.port is not None:
            parts.append(f"live view on ws://{settings.host}:{view.port}")
        if settings.record is not None:
            parts.append(f"recording to {settings.record}")
        if settings.record_ros2 is not None:
            parts.append(f"recording ROS 2 domain {settings.ros_domain} to "
                         f"{settings.record_ros2}")
        if settings.common.json:
            print(json.dumps({"event": "ready", "expr": settings.expr,
                              "port": None if view is None else view.port,
                              "record": None if settings.record is None
                              else str(settings.record),
                              "record_ros2": None if settings.record_ros2 is None
                              else str(settings.record_ros2)}), flush=True)
        watched = f" ({settings.expr})" if view is not None else ""
        print(f"monitor: {'; '.join(parts)}{watched}; Ctrl-C to stop",
              file=sys.stderr, flush=True)

    async with await ZenohTransport.open(config) as bus:
        if settings.duration is not None:
            asyncio.get_running_loop().call_later(settings.duration, stop.set)
        recorder = None
        if settings.record_ros2 is not None:
            recorder = Ros2BagRecorder(bus, settings.record_ros2, domain=settings.ros_domain,
                                       style=settings.ros2_keys, limit=settings.count)
            recorder.start()
        async with asyncio.TaskGroup() as tg:
            bag_task = None if recorder is None else tg.create_task(recorder.run(stop))
            if view is not None:
                stats = await bridge(bus, settings.expr, view, stop, clock_ns=time.time_ns,
                                     ready=ready)
            else:
                stats = BridgeStats()
                ready()
                await stop.wait()
        return stats, None if bag_task is None else bag_task.result()
