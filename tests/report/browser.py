"""A real headless browser for the map pages: Debian's chromium driven by Playwright.

Skipped with the reason when Playwright or /usr/bin/chromium is absent (``make test`` installs
chromium as root when apt-get is there). Playwright's own browsers are never downloaded.

No request leaves the machine: every request is routed here. The page itself (file:// or
127.0.0.1) goes through; OpenStreetMap tile requests are answered here, either refused as if
offline (``tiles="offline"``) or with a plain 256 px PNG (``tiles="online"``); anything else is
refused and recorded in ``Watch.outside`` (a test asserts it stays empty: no CDN).

Console errors: Chromium logs every failed resource load as a console error ("Failed to load
resource: ..."). Those whose URL is an OSM tile are network errors of the offline basemap, kept
apart in ``Watch.tile_errors``; every other console error or warning, and every uncaught script
exception, is a failure (``Watch.errors``).
"""

from __future__ import annotations

import re
import struct
import zlib
from dataclasses import dataclass, field
from pathlib import Path

import pytest

CHROMIUM = Path("/usr/bin/chromium")
ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
        "--disable-background-networking", "--disable-component-update", "--disable-sync"]
TILE = re.compile(r"^https://tile\.openstreetmap\.org/\d+/\d+/\d+\.png$")
LOCAL = re.compile(r"^(file:|data:|blob:|about:|https?://127\.0\.0\.1[:/])")


def skip_reason() -> str | None:
    """Why the browser tests cannot run here, or None."""
    try:
        import playwright.sync_api  # noqa: F401
    except ImportError:
        return "playwright is not installed (pip install -e '.[dev]')"
    if not CHROMIUM.exists():
        return f"{CHROMIUM} is missing (as root: apt-get install chromium; `make test` does it)"
    return None


def solid_png(rgb=(170, 211, 223), size: int = 256) -> bytes:
    """A one-colour PNG (the 'online' tile)."""
    raw = b"".join(b"\x00" + bytes(rgb) * size for _ in range(size))

    def chunk(tag: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + tag + data + struct.pack(">I", zlib.crc32(tag + data))

    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", size, size, 8, 2, 0, 0, 0))
            + chunk(b"IDAT", zlib.compress(raw, 9)) + chunk(b"IEND", b""))


@dataclass
class Watch:
    """What one page did: console errors, tile requests, refused outside requests."""

    errors: list[str] = field(default_factory=list)
    tile_errors: list[str] = field(default_factory=list)
    tiles: list[str] = field(default_factory=list)
    outside: list[str] = field(default_factory=list)


def launched():
    """A running chromium (a generator: it yields the Browser and closes it with Playwright's
    driver when resumed), or skips with the reason."""
    reason = skip_reason()
    if reason:
        pytest.skip(reason)
    from playwright.sync_api import sync_playwright
    with sync_playwright() as pw:
        b = pw.chromium.launch(executable_path=str(CHROMIUM), args=ARGS, headless=True, timeout=30_000)
        try:
            yield b
        finally:
            b.close()


@pytest.fixture(scope="module")
def browser():
    """One chromium for the module's tests (about 1.5 s and 2 s of CPU to start, with
    Playwright's driver). tests/report/ has one per worker instead (its conftest.py)."""
    yield from launched()


def open_page(browser, url: str, *, tiles: str = "offline", size=(1000, 700)):
    """A new page at ``url`` with every request routed (see the module doc) -> (page, Watch).
    The caller closes ``page.context``."""
    png = solid_png()
    watch = Watch()
    ctx = browser.new_context(viewport={"width": size[0], "height": size[1]}, service_workers="block")

    def route(r):
        u = r.request.url
        if TILE.match(u):
            watch.tiles.append(u)
            if tiles == "online":
                r.fulfill(status=200, content_type="image/png", body=png)
            else:
                r.abort("internetdisconnected")
        elif LOCAL.match(u):
            r.continue_()
        else:
            watch.outside.append(u)
            r.abort("blockedbyclient")

    ctx.route("**/*", route)
    page = ctx.new_page()
    page.set_default_timeout(15_000)

    def on_console(msg):
        if msg.type not in ("error", "warning"):
            return
        where = (msg.location or {}).get("url", "")
        if msg.text.startswith("Failed to load resource") and TILE.match(where):
            watch.tile_errors.append(where)
        else:
            watch.errors.append(f"console {msg.type}: {msg.text} ({where})")

    page.on("console", on_console)
    page.on("pageerror", lambda err: watch.errors.append(f"uncaught: {err}"))
    page.goto(url, wait_until="load")
    return page, watch

