"""A user's zenoh JSON5 file (--zenoh-config) replaces our defaults; bad files are one line."""

from __future__ import annotations

import asyncio
from pathlib import Path

import pytest

from bus.config import ZenohConfig
from bus.errors import ConfigError
from bus.keys import Keys
from bus.messages import CmdVel
from bus.zenoh_transport import ZenohTransport
from tests.fixtures.net import free_port

K = Keys()


def test_file_config_joins_the_bus(tmp_path: Path) -> None:
    port = free_port()
    f = tmp_path / "peer.json5"
    f.write_text(
        "// a user's own zenoh config\n"
        "{ mode: 'peer',\n"
        f"  connect: {{ endpoints: ['tcp/127.0.0.1:{port}'] }},\n"
        "  listen: { endpoints: ['tcp/127.0.0.1:0'] },\n"
        "  scouting: { multicast: { enabled: false } } }\n"
    )

    async def scenario() -> None:
        async with await ZenohTransport.open(ZenohConfig.loopback(port)) as hub, \
                await ZenohTransport.open(ZenohConfig.from_file(f)) as user:
            assert user.role == "file"
            sub = hub.subscribe(K.cmd_vel, expected=CmdVel)
            assert await user.wait_for_subscribers(K.cmd_vel, 10)
            cmd = CmdVel(stamp=0.5, v=0.2, omega=0.0)
            await user.publish(K.cmd_vel, cmd)
            assert await sub.recv(10) == (K.cmd_vel, cmd)

    asyncio.run(asyncio.wait_for(scenario(), 30))


@pytest.mark.parametrize(
    ("text", "match"),
    [("{ mode: 'peer', no_such_option: 1 }", r"rejected by zenoh: unknown field `no_such_option`"),
     ("{ mode: ", "rejected by zenoh"),
     ("{ mode: 'warp' }", "rejected by zenoh")],
)
def test_bad_file_is_a_config_error_naming_it(tmp_path: Path, text: str, match: str) -> None:
    f = tmp_path / "bad.json5"
    f.write_text(text)

    async def scenario() -> None:
        await ZenohTransport.open(ZenohConfig.from_file(f))

    with pytest.raises(ConfigError, match=match) as exc:
        asyncio.run(asyncio.wait_for(scenario(), 30))
    assert str(f) in str(exc.value) and "\n" not in str(exc.value)
