"""The playground in a real browser: Debian's Chromium driven by Playwright, against a real uvicorn process.

* ``chromium``: ``/usr/bin/chromium``, installed by ``scripts/system-packages.sh`` when missing
  (as ``make test`` does); Playwright downloads no browser of its own.
* ``server``: ``uvicorn --factory service.app:create_app`` on a free loopback port, data under a
  temporary directory, stopped at the end of the session.
* ``page``: a fresh browser context per test (1280x800 unless the test asks otherwise) whose
  console errors, uncaught exceptions and failed requests fail the test; a test that provokes an API
  error on purpose lists the statuses it expects with ``page_errors.allow(422)``.
"""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import httpx
import pytest

REPO = Path(__file__).resolve().parents[2]
CHROMIUM = Path("/usr/bin/chromium")
#: Flags seen working on this machine kind (see shared/NOTES.md): software WebGL through SwiftShader.
CHROMIUM_ARGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
]
#: Seconds for the server to answer /healthz with a live worker.
STARTUP_SECONDS = 120


def ensure_chromium() -> Path:
    if not CHROMIUM.exists():
        script = REPO / "scripts" / "system-packages.sh"
        result = subprocess.run(["sh", str(script)], capture_output=True, text=True, timeout=900)
        if result.returncode != 0 or not CHROMIUM.exists():
            pytest.fail(f"Chromium is missing and {script} could not install it:\n{result.stdout}\n{result.stderr}")
    return CHROMIUM


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


@dataclass
class Server:
    url: str
    data_dir: Path
    log: Path


@pytest.fixture(scope="session")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    root = tmp_path_factory.mktemp("playground-server")
    port = free_port()
    log = root / "server.log"
    env = dict(os.environ)
    env.update({
        "KNOTWORK_DATA_DIR": str(root / "var"),
        "KNOTWORK_WORKERS": "1",
        "KNOTWORK_LOG_LEVEL": "warning",
    })
    env.pop("KNOTWORK_API_KEY", None)  # the playground is served without a key
    with open(log, "wb") as out:
        process = subprocess.Popen(
            [sys.executable, "-m", "uvicorn", "--factory", "service.app:create_app", "--host", "127.0.0.1",
             "--port", str(port), "--no-access-log"],
            cwd=REPO,
            env=env,
            stdout=out,
            stderr=subprocess.STDOUT,
        )
    url = f"http://127.0.0.1:{port}"
    try:
        deadline = time.monotonic() + STARTUP_SECONDS
        while True:
            if process.poll() is not None:
                pytest.fail(f"the server exited with {process.returncode}:\n{log.read_text()[-4000:]}")
            try:
                health = httpx.get(f"{url}/healthz", timeout=2).json()
                if health.get("status") == "ok":
                    break
            except (httpx.HTTPError, ValueError):
                pass
            if time.monotonic() > deadline:
                pytest.fail(f"the server did not become healthy in {STARTUP_SECONDS} s:\n{log.read_text()[-4000:]}")
            time.sleep(0.25)
        yield Server(url, root / "var", log)
    finally:
        process.terminate()
        try:
            process.wait(timeout=20)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait(timeout=10)


@pytest.fixture(scope="session")
def browser() -> Iterator[object]:
    from playwright.sync_api import sync_playwright

    executable = ensure_chromium()
    with sync_playwright() as playwright:
        # launch() starts Chromium with a fresh temporary profile (user-data-dir) and removes it afterwards.
        instance = playwright.chromium.launch(executable_path=str(executable), headless=True, args=CHROMIUM_ARGS)
        yield instance
        instance.close()


@dataclass
class PageErrors:
    """Console errors, uncaught exceptions and failed requests of one page."""

    messages: list[str] = field(default_factory=list)
    allowed_statuses: set[int] = field(default_factory=set)

    def allow(self, *statuses: int) -> None:
        self.allowed_statuses.update(statuses)

    def unexpected(self) -> list[str]:
        allowed = tuple(f"status of {s} " for s in self.allowed_statuses)
        return [m for m in self.messages if not (m.startswith("console: Failed to load resource") and
                                                  any(a in m for a in allowed))]


@pytest.fixture
def page_errors() -> PageErrors:
    return PageErrors()


@pytest.fixture
def viewport() -> dict[str, int]:
    return {"width": 1280, "height": 800}


@pytest.fixture
def page(browser: object, server: Server, page_errors: PageErrors, viewport: dict[str, int]) -> Iterator[object]:
    context = browser.new_context(viewport=viewport, accept_downloads=True, base_url=server.url)  # type: ignore[attr-defined]
    context.set_default_timeout(30_000)
    page = context.new_page()
    page.on("console", lambda m: m.type == "error" and page_errors.messages.append(f"console: {m.text}"))
    page.on("pageerror", lambda e: page_errors.messages.append(f"pageerror: {e}"))
    page.on("requestfailed", lambda r: page_errors.messages.append(f"requestfailed: {r.url} {r.failure}"))
    try:
        yield page
        assert page_errors.unexpected() == [], "the page logged errors"
    finally:
        context.close()
