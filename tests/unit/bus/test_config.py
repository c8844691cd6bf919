import json
from pathlib import Path

import pytest

from bus.config import DEFAULT_HUB, EPHEMERAL, ZenohConfig
from bus.errors import ConfigError


def inserts(attempt: object) -> dict[str, object]:
    return {k: json.loads(v) for k, v in attempt.inserts}  # type: ignore[attr-defined]


def test_default_is_the_7447_hub_scheme() -> None:
    hub, member = ZenohConfig().attempts()
    assert hub.role == "hub" and hub.fallback_on_listen_error
    h, m = inserts(hub), inserts(member)
    assert h["listen/endpoints"] == [DEFAULT_HUB] == ["tcp/127.0.0.1:7447"]
    assert "connect/endpoints" not in h
    assert m["listen/endpoints"] == [EPHEMERAL]
    assert m["connect/endpoints"] == [DEFAULT_HUB]
    for d in (h, m):
        assert d["mode"] == "peer"
        assert d["scouting/multicast/enabled"] is False
        assert d["scouting/gossip/enabled"] is True


def test_loopback_port_and_connect_option() -> None:
    hub, _member = ZenohConfig.loopback(17001).attempts()
    assert inserts(hub)["listen/endpoints"] == ["tcp/127.0.0.1:17001"]
    (only,) = ZenohConfig.from_options(None, ["tcp/10.0.0.5:7447"]).attempts()
    assert inserts(only)["connect/endpoints"] == ["tcp/10.0.0.5:7447"]
    assert inserts(only)["listen/endpoints"] == [EPHEMERAL]


def test_client_mode_connects_to_the_hub() -> None:
    (only,) = ZenohConfig(mode="client").attempts()
    assert inserts(only)["mode"] == "client"
    assert inserts(only)["connect/endpoints"] == [DEFAULT_HUB]


def test_file_overrides_everything(tmp_path: Path) -> None:
    f = tmp_path / "z.json5"
    f.write_text("{ mode: 'client', connect: { endpoints: ['tls/example.org:7447'] } }")
    cfg = ZenohConfig.from_options(str(f), ["tcp/127.0.0.1:9"])
    (only,) = cfg.attempts()
    assert only.role == "file" and only.base_json5 == f.read_text()
    assert inserts(only) == {"connect/endpoints": ["tcp/127.0.0.1:9"]}
    assert str(f) in cfg.describe()


@pytest.mark.parametrize(
    ("content", "match"),
    [(None, "no such file"), ("", "empty file"), (b"\xff\xfe", "not UTF-8")],
)
def test_bad_files(tmp_path: Path, content: str | bytes | None, match: str) -> None:
    f = tmp_path / "z.json5"
    if isinstance(content, bytes):
        f.write_bytes(content)
    elif content is not None:
        f.write_text(content)
    with pytest.raises(ConfigError, match=match):
        ZenohConfig.from_file(f)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [({"mode": "broker"}, "bad zenoh mode"), ({"hub": "127.0.0.1:7447"}, "bad zenoh endpoint"),
     ({"connect": ("tcp",)}, "bad zenoh endpoint"), ({"lease_ms": 5}, "lease")],
)
def test_bad_settings(kwargs: dict[str, object], match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        ZenohConfig(**kwargs)  # type: ignore[arg-type]
