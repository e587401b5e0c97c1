"""How the server's messages reach the browser: TCP_NODELAY, and one socket write per Bokeh message.

Bokeh sends each protocol message as several websocket frames: header, metadata, content, then a
header frame and a payload frame per binary buffer (a λ change of the dashboard: 3 + 2 x 22 = 47
frames). Panel's ``dispatch_tornado`` writes them one by one, and with TCP_NODELAY each write is its
own ``send`` system call and TCP segment.

* **TCP_NODELAY** on every Bokeh websocket: without it Nagle's algorithm holds the second frame until
  the client's delayed ACK (about 40 ms on Linux), so every update arrives at least 40 ms late.
  Measured on loopback: idle round trip 44 -> 2 ms. ``IMC_TCP_NODELAY=0`` turns it off.
* **One write per message**: the frames Panel's dispatch produces are collected and handed to the
  socket as one write (the bytes on the wire are identical). On the slower development machine a
  system call costs about 0.2 ms; the λ change's patch left the server in one write instead of 47, and
  the browser benchmark's step went from median 87 / p95 129-132 ms to 70-80 / 85-126 ms (6 runs).
  ``IMC_COALESCE_WRITES=0`` turns it off.

:func:`install` is idempotent and process-wide (it configures the libraries, not a session); the
app script, the in-process server of the tests and ``deploy/server_setup.py`` call it.
"""

from __future__ import annotations

import contextlib
import os
from typing import Any

#: Marker on the patched functions, so that installing twice wraps once.
_MARKER = "_imc_transport"


def install() -> None:
    """Apply the transport settings the environment asks for (both on by default)."""
    if os.environ.get("IMC_TCP_NODELAY", "1") != "0":
        _enable_websocket_nodelay()
    if os.environ.get("IMC_COALESCE_WRITES", "1") != "0":
        _coalesce_message_writes()


def _enable_websocket_nodelay() -> None:
    from bokeh.server.views.ws import WSHandler

    if getattr(WSHandler.open, _MARKER, False):
        return
    original_open = WSHandler.open

    def open(self: Any, *args: Any, **kwargs: Any) -> Any:
        with contextlib.suppress(Exception):  # never refuse a connection over a socket option
            self.set_nodelay(True)
        return original_open(self, *args, **kwargs)

    setattr(open, _MARKER, True)
    open.__wrapped__ = original_open  # type: ignore[attr-defined]
    WSHandler.open = open


def _coalesce_message_writes() -> None:
    import panel.io.document as panel_document

    if getattr(panel_document.dispatch_tornado, _MARKER, False):
        return
    panel_document.dispatch_tornado = coalesced(panel_document.dispatch_tornado)


def coalesced(dispatch: Any) -> Any:
    """Wrap Panel's ``dispatch_tornado`` so that the frames of one call reach the socket in one write.

    The frames are built exactly as before (Tornado's own framing); only the stream's ``write`` is
    replaced, for the duration of the call, by one that collects them. Every collected write's future
    resolves with the single real write, so Panel's error handling sees the same outcome.
    """
    from tornado.concurrent import Future, chain_future
    from tornado.iostream import StreamClosedError

    def dispatch_coalesced(conn: Any, events: Any = None, msg: Any = None) -> Any:
        stream = getattr(getattr(conn._socket, "ws_connection", None), "stream", None)
        if stream is None or "write" in getattr(stream, "__dict__", {}):  # no Tornado stream, or collecting
            return dispatch(conn, events, msg)
        chunks: list[bytes] = []
        written: Future[None] = Future()

        def collect(data: bytes | memoryview) -> Future[None]:
            chunks.append(bytes(data))
            return written

        stream.write = collect
        try:
            futures = dispatch(conn, events, msg)
        finally:
            del stream.write
        if not chunks:  # a closing connection: nothing was written, nobody waits
            return futures
        try:
            chain_future(stream.write(b"".join(chunks)), written)
        except StreamClosedError as err:  # what Tornado's own write would have raised: the futures carry it
            written.set_exception(err)
        return futures

    setattr(dispatch_coalesced, _MARKER, True)
    dispatch_coalesced.__wrapped__ = dispatch  # type: ignore[attr-defined]
    return dispatch_coalesced
