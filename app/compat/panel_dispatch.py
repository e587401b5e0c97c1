"""One socket write per Bokeh message: wrap Panel's ``dispatch_tornado``.

What it fixes
    Bokeh sends each protocol message as several websocket frames: header, metadata, content, then a
    header frame and a payload frame per binary buffer (a λ change of the dashboard: 3 + 2 x 22 = 47
    frames). Panel's ``dispatch_tornado`` writes them one by one, and with TCP_NODELAY
    (:mod:`app.compat.bokeh_ws_nodelay`) each write is its own ``send`` system call and TCP segment.
    The wrapper collects the frames Tornado's own framing produces during one call and hands them to
    the socket as one write: the bytes on the wire are identical. Figures: docs/performance.md.
Written against
    Panel 1.9.4 (``panel/io/document.py``: ``dispatch_tornado(conn, events=None, msg=None)``, looked
    up as a module global by ``dispatch_notify``) and Tornado 6.6 (``WebSocketProtocol13.stream``).
Without it
    47 system calls per λ change instead of one.
Test that fails without it
    ``tests/app/test_transport.py::test_install_wraps_once`` (and the tests of :func:`coalesced`).
"""

from __future__ import annotations

from typing import Any

from .gate import applies, replace_once

#: Marker on the wrapper, so that installing twice wraps once.
MARKER = "_imc_coalesced"

ACTIVE = applies("panel_dispatch", "panel", "each Bokeh message leaves in one socket write per frame")


def install() -> bool:
    """Wrap ``panel.io.document.dispatch_tornado`` (idempotent); whether it is wrapped now."""
    if not ACTIVE:
        return False
    import panel.io.document as panel_document

    replace_once(panel_document, "dispatch_tornado", MARKER, coalesced)
    return True


def coalesced(dispatch: Any) -> Any:
    """Wrap Panel's ``dispatch_tornado`` so that the frames of one call reach the socket in one write.

    The frames are built exactly as before (Tornado's own framing); only the stream's ``write`` is
    replaced, for the duration of the call, by one that collects them. Every collected write's future
    resolves with the single real write, so Panel's error handling sees the same outcome.

    Examples
    --------
    >>> import panel.io.document as panel_document
    >>> callable(coalesced(panel_document.dispatch_tornado))
    True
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

    return dispatch_coalesced
