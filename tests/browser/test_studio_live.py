"""Issue 15, point 6: a real viewer in a real browser watches a live delivery.

The last open-source Foxglove Studio (`@foxglove/studio-base` 1.48, `tests/browser/host`) in
Debian's headless chromium, driven by playwright, opened on the shipped layout
(`config/foxglove-layout.json`) and the Foxglove WebSocket data source; between it and a live
`monitor --foxglove` sits `tests.fixtures.foxglove_relay` (Studio speaks
``foxglove.websocket.v1``, the SDK ``foxglove.sdk.v1``). Real zenoh on loopback, the real
runtime and pybullet simulator run a scripted delivery; the test reads the page's text: the
view's topic names in the Topics list and the dialog's log line in the Log panel. It saves a
screenshot in its temporary folder, or to ``docs/img/studio-live.png`` (the README's picture)
when ``KRR_SCREENSHOT=1`` is set, so a test run leaves the tracked picture alone.

Needs `scripts/install_browser_test.sh` (chromium, playwright, the npm packages); without them
it skips and says what is missing.
"""

from __future__ import annotations

import asyncio
import contextlib
import functools
import http.server
import json
import os
import shutil
import signal
import sys
import threading
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from bus.config import ZenohConfig
from bus.zenoh_transport import ZenohTransport
from tests.fixtures.net import free_port

ROOT = Path(__file__).resolve().parents[2]
HOST = ROOT / "tests" / "browser" / "host"
LAYOUT = ROOT / "config" / "foxglove-layout.json"
STUDIO = HOST / "node_modules" / "@foxglove" / "studio-base" / "assets" / "index.js"
SCREENSHOT = ROOT / "docs" / "img" / "studio-live.png"
CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
CHROMIUM_ARGS = ["--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update",
                 "--disable-sync"]
"""Without the background-networking flags chromium's own connections are refused by a closed
network (and slow its start); the sandbox needs user namespaces a container may not have."""
ENV = {**os.environ, "PYTHONPATH": str(ROOT), "PYTHONUNBUFFERED": "1"}
TOPICS = ("/map", "/tf", "/pose", "/scan", "/walkers", "/belief", "/log", "/nav/goal")

pytestmark = [pytest.mark.slow, pytest.mark.sim]


def _missing() -> str | None:
    if not Path(CHROMIUM).exists():
        return "chromium is not installed"
    try:
        import playwright  # noqa: F401
    except ImportError:
        return "playwright is not installed"
    if not STUDIO.exists():
        return f"{STUDIO.relative_to(ROOT)} is missing"
    return None


@pytest.fixture
def host_url() -> Iterator[str]:
    """The host page on a local HTTP server, with the shipped layout as ./layout.json."""

    class Handler(http.server.SimpleHTTPRequestHandler):
        def translate_path(self, path: str) -> str:
            if path.split("?", 1)[0] == "/layout.json":
                return str(LAYOUT)
            return super().translate_path(path)

        def log_message(self, *args: Any) -> None:
            pass

    server = http.server.ThreadingHTTPServer(
        ("127.0.0.1", 0), functools.partial(Handler, directory=str(HOST)))
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    try:
        yield f"http://127.0.0.1:{server.server_address[1]}/index.html"
    finally:
        server.shutdown()
        server.server_close()


async def start(*args: str) -> asyncio.subprocess.Process:
    return await asyncio.create_subprocess_exec(
        sys.executable, "-m", "assistant.cli", *args, stdin=asyncio.subprocess.DEVNULL,
        stdout=asyncio.subprocess.PIPE, stderr=asyncio.subprocess.PIPE, env=ENV, cwd=ROOT)


async def until_text(page: Any, *needles: str, timeout: float) -> str:
    """The page's text once it holds every needle (else fail naming the missing ones)."""
    loop = asyncio.get_running_loop()
    end = loop.time() + timeout
    while True:
        text: str = await page.inner_text("body")
        missing = [n for n in needles if n not in text]
        if not missing:
            return text
        if loop.time() > end:
            raise AssertionError(f"not in the page after {timeout:.0f} s: {missing}; "
                                 f"page text: {text[:1500]!r}")
        await asyncio.sleep(0.5)


async def close_hint(page: Any) -> None:
    """Close the 3D panel's "Open settings" hint, if it shows (for a clean screenshot)."""
    dismiss = page.get_by_role("tooltip").get_by_role("button", name="Dismiss")
    for _ in range(3):  # a busy page may miss a click; the shot is only nicer without it
        if not await dismiss.count():
            return
        with contextlib.suppress(Exception):
            await dismiss.first.click(timeout=10_000)
        await asyncio.sleep(0.5)


def test_studio_shows_a_live_delivery(tmp_path: Path, host_url: str) -> None:
    missing = _missing()
    if missing is not None:
        pytest.skip(f"{missing}: run scripts/install_browser_test.sh")
    from playwright.async_api import async_playwright

    from tests.fixtures.foxglove_relay import FoxgloveRelay

    script = tmp_path / "script.txt"
    script.write_text("a coke for bob to office two\n" + "yes\n" * 12)
    port, ws_port = free_port(), free_port()
    errors: list[str] = []

    async def scenario() -> tuple[dict[str, str], FoxgloveRelay]:
        seen: dict[str, str] = {}
        async with await ZenohTransport.open(ZenohConfig.loopback(port)) as hub:
            monitor = await start("monitor", "--foxglove", "--port", str(ws_port), "--json",
                                  "--connect", f"tcp/127.0.0.1:{port}")
            assert monitor.stdout is not None
            ready = json.loads(await asyncio.wait_for(monitor.stdout.readline(), 60))
            assert ready["event"] == "ready"
            assert await hub.wait_for_subscribers("krr/robot1/pose", 20)
            try:
                async with (FoxgloveRelay(f"ws://127.0.0.1:{ws_port}") as relay,
                            async_playwright() as pw):
                    browser = await pw.chromium.launch(executable_path=CHROMIUM,
                                                       args=CHROMIUM_ARGS)
                    page = await browser.new_page(viewport={"width": 1400, "height": 850})
                    page.on("pageerror", lambda exc: errors.append(str(exc)))
                    await page.goto(f"{host_url}?ds=foxglove-websocket&ds.url={relay.url}")
                    # Connected: the server's name and the advertised view channels.
                    seen["connected"] = await until_text(page, "krr-assistant", *TOPICS,
                                                         timeout=120)
                    rt = await start("run", "--json", "--tts", "none", "--bus-port", str(port),
                                     "--state-dir", str(tmp_path / "state"),
                                     "--script", str(script))
                    try:
                        # The dialog's first turn, then the robot on its way (for the shot).
                        # (The Log panel draws only its last lines: read each when it shows.)
                        seen["dialog"] = await until_text(page, "turn 1: heard", timeout=180)
                        await until_text(page, "goal d", timeout=180)
                        await asyncio.sleep(1.5)  # the robot on its way, the scan drawn
                        await close_hint(page)
                        shot = (SCREENSHOT if os.environ.get("KRR_SCREENSHOT") == "1"
                                else tmp_path / SCREENSHOT.name)
                        shot.parent.mkdir(parents=True, exist_ok=True)
                        await page.screenshot(path=str(shot))
                        assert rt.stdout is not None
                        await asyncio.wait_for(rt.stdout.read(), 300)
                        assert await asyncio.wait_for(rt.wait(), 30) == 0
                    finally:
                        if rt.returncode is None:
                            rt.kill()
                            await rt.wait()
                    seen["done"] = await until_text(page, "outcome=", timeout=30)
                    await browser.close()
            finally:
                monitor.send_signal(signal.SIGTERM)
                await asyncio.wait_for(monitor.wait(), 30)
        return seen, relay

    seen, relay = asyncio.run(asyncio.wait_for(scenario(), 600))

    for topic in TOPICS:  # the Topics list of the Data source sidebar
        assert f"\n{topic}\n" in seen["connected"], topic
    assert 'turn 1: heard "a coke for bob to office two"' in seen["dialog"]  # the Log panel
    assert "[dialog]" in seen["dialog"] and "[task]" in seen["done"]
    # What crossed the relay unchanged: Studio understood the SDK's server info and channels,
    # subscribed, and drew from binary message data.
    assert relay.viewers >= 1
    assert relay.down["serverInfo"] >= 1 and relay.down["advertise"] >= 1
    assert relay.up["subscribe"] >= 1 and relay.down["binary:1"] > 0
    assert not errors, errors
