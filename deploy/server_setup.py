"""Per-process setup for `panel serve --setup` (passed by deploy/entrypoint.sh).

The websocket transport (TCP_NODELAY, one socket write per Bokeh message) is
`app.transport.install()`, which the app script also calls; it is applied here
too so that it is in place before the first connection.  The rest of this file
is memory: when garbage collection runs and how freed memory goes back to the OS.
"""
import os

from app.transport import install as install_transport

install_transport()


def _enable_memory_trim(period_s: float, quiet_s: float, max_defer_s: float) -> None:
    """After sessions are discarded, collect garbage and hand freed heap back to the OS
    (glibc malloc_trim), so a server's RSS returns near idle when users leave.

    A full ``gc.collect()`` walks every live object: with 60 open sessions that stops the
    event loop for over a second, and every session's update waits.  So the collection runs
    (at most every ``period_s``) only once no browser message has arrived for ``quiet_s``,
    or when one has been pending for ``max_defer_s`` on a server that is never quiet.
    Panel's own ``gc.collect()`` after each discarded session goes through the same gate.
    In between, every tick moves the surviving objects to the permanent generation
    (``gc.freeze``), so Python's automatic full collections do not walk the open sessions
    either; the gated collection unfreezes them first, so discarded sessions are freed."""
    import ctypes
    import gc
    import time

    import panel.io.document as panel_document
    from bokeh.server.session import ServerSession
    from bokeh.server.views.ws import WSHandler
    from tornado.ioloop import IOLoop, PeriodicCallback

    try:
        trim = ctypes.CDLL("libc.so.6").malloc_trim
    except (OSError, AttributeError):
        trim = None
    state = {"dirty_since": None, "last_message": 0.0}

    def mark_dirty() -> None:
        if state["dirty_since"] is None:
            state["dirty_since"] = time.monotonic()

    original_destroy = ServerSession.destroy

    def destroy(self, *args, **kwargs):
        mark_dirty()
        return original_destroy(self, *args, **kwargs)

    ServerSession.destroy = destroy
    panel_document._garbage_collect = mark_dirty

    original_on_message = WSHandler.on_message

    def on_message(self, fragment):
        state["last_message"] = time.monotonic()
        return original_on_message(self, fragment)

    WSHandler.on_message = on_message

    def tick():
        since = state["dirty_since"]
        now = time.monotonic()
        if since is None or (now - state["last_message"] < quiet_s and now - since < max_defer_s):
            gc.freeze()
            return
        state["dirty_since"] = None
        gc.unfreeze()
        gc.collect()
        gc.freeze()
        if trim is not None:
            trim(0)

    def start():
        gc.freeze()
        PeriodicCallback(tick, period_s * 1000).start()

    IOLoop.current().add_callback(start)


def _log_slow_collections(threshold_s: float) -> None:
    """One warning line per full garbage collection that stopped the server longer than ``threshold_s``."""
    import gc
    import logging
    import time

    log = logging.getLogger("imc.gc")
    started = {"t": 0.0}

    def callback(phase, info):
        if phase == "start":
            started["t"] = time.perf_counter()
        elif info.get("generation") == 2 and (took := time.perf_counter() - started["t"]) > threshold_s:
            log.warning("full garbage collection stopped the server for %.2f s (%d collected)", took,
                        info.get("collected", 0))

    gc.callbacks.append(callback)


_log_slow_collections(float(os.environ.get("IMC_GC_WARN_S", "0.25")))

_TRIM_PERIOD_S = float(os.environ.get("IMC_MEMORY_TRIM_S", "10"))
if _TRIM_PERIOD_S > 0:
    _enable_memory_trim(_TRIM_PERIOD_S,
                        quiet_s=float(os.environ.get("IMC_MEMORY_TRIM_QUIET_S", "3")),
                        max_defer_s=float(os.environ.get("IMC_MEMORY_TRIM_MAX_DEFER_S", "300")))
