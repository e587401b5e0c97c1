"""TCP_NODELAY on every Bokeh websocket: wrap Bokeh's ``WSHandler.open``.

What it fixes
    Without TCP_NODELAY, Nagle's algorithm holds the second frame of each Bokeh message until the
    client's delayed ACK (about 40 ms on Linux), so every update arrives at least 40 ms late (measured
    on loopback: idle round trip 44 -> 2 ms). Tornado's ``WebSocketHandler.set_nodelay`` is public;
    Bokeh's server gives no hook to call it for its own handler, so its ``open`` is wrapped.
Written against
    Bokeh 3.9.2 (``bokeh/server/views/ws.py``: ``WSHandler.open``) and Tornado 6.6
    (``WebSocketHandler.set_nodelay``).
Without it
    Every update waits for the client's delayed ACK.
Test that fails without it
    ``tests/app/test_compat.py::test_websocket_has_tcp_nodelay``.
"""

from __future__ import annotations

import contextlib
from typing import Any

from .gate import applies, replace_once

#: Marker on the wrapper, so that installing twice wraps once.
MARKER = "_imc_nodelay"

ACTIVE = applies("bokeh_ws_nodelay", "bokeh", "every update waits about 40 ms for the client's delayed ACK")


def install() -> bool:
    """Wrap ``WSHandler.open`` to set TCP_NODELAY (idempotent); whether it is wrapped now."""
    if not ACTIVE:
        return False
    from bokeh.server.views.ws import WSHandler

    def nodelay(original_open: Any) -> Any:
        def open(self: Any, *args: Any, **kwargs: Any) -> Any:
            with contextlib.suppress(Exception):  # never refuse a connection over a socket option
                self.set_nodelay(True)
            return original_open(self, *args, **kwargs)

        return open

    replace_once(WSHandler, "open", MARKER, nodelay)
    return True
