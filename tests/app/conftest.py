"""Fixtures for the dashboard's server-side tests: an in-process server and bokeh.client sessions."""

from __future__ import annotations

import logging
import sys
from collections.abc import Callable, Iterator
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

import pytest  # noqa: E402
from app_client import DEFAULTS, Client  # noqa: E402
from support.serving import ServedApp, serve  # noqa: E402


class LogCapture(logging.Handler):
    """Every log record of the process (the server runs in a thread of this process)."""

    def __init__(self) -> None:
        super().__init__(level=logging.DEBUG)
        self.records: list[logging.LogRecord] = []

    def emit(self, record: logging.LogRecord) -> None:
        self.records.append(record)

    def tracebacks(self) -> list[str]:
        """Records that carry a traceback or are errors."""
        out = []
        for r in self.records:
            text = r.getMessage()
            if r.exc_info or r.exc_text or "Traceback" in text or r.levelno >= logging.ERROR:
                out.append(f"{r.name}: {text[:300]}")
        return out


@pytest.fixture(scope="session")
def server_log() -> Iterator[LogCapture]:
    """Capture the whole process's logging (root logger, DEBUG and up) for the session."""
    handler = LogCapture()
    root = logging.getLogger()
    old_level = root.level
    root.addHandler(handler)
    root.setLevel(logging.INFO)
    yield handler
    root.removeHandler(handler)
    root.setLevel(old_level)


@pytest.fixture(scope="session")
def served(server_log: LogCapture) -> Iterator[ServedApp]:
    """The dashboard served in-process on a free port, each page whole in its first document.

    bokeh.client drops server patches that arrive while it waits for a reply and never sends the
    ``document_ready`` event a browser sends, so it would never receive the views a progressive page
    adds after it (tests/app/test_page_load.py tests that page with browser-like sessions).
    """
    app = serve(progressive=False)
    yield app
    app.stop()


@pytest.fixture(scope="module")
def shared_client(served: ServedApp) -> Iterator[Client]:
    """One client session per test module (sessions take a second or two to build)."""
    c = Client(served)
    yield c
    c.close()


@pytest.fixture
def client(shared_client: Client) -> Client:
    """The module's client session, its server-side state reset to the defaults."""
    shared_client.reset(**DEFAULTS)
    return shared_client


@pytest.fixture
def make_client(served: ServedApp) -> Iterator[Callable[..., Client]]:
    """Factory of client sessions with URL arguments; all are closed afterwards."""
    made: list[Client] = []

    def _make(arguments: dict[str, str] | None = None) -> Client:
        c = Client(served, arguments)
        made.append(c)
        return c

    yield _make
    for c in made:
        c.close()
