"""How the server's messages reach the browser: TCP_NODELAY, one socket write per Bokeh message, no
MathJax bundle on the page.

* **TCP_NODELAY** on every Bokeh websocket (:mod:`app.compat.bokeh_ws_nodelay`): without it every
  update waits for the client's delayed ACK. ``IMC_TCP_NODELAY=0`` turns it off.
* **One write per message** (:mod:`app.compat.panel_dispatch`): the frames of one Bokeh message are
  handed to the socket as one write (the bytes on the wire are identical). ``IMC_COALESCE_WRITES=0``
  turns it off.
* **No MathJax bundle** (:mod:`app.compat.panel_mathjax`): a page loads BokehJS's MathJax (1.8 MB) only
  if a text pane holds TeX for it; the dashboard's formulas are KaTeX.

:func:`install` is idempotent and process-wide (it configures the libraries, not a session); the
app's entry script, the in-process server of the tests and ``deploy/server_setup.py`` call it.
"""

from __future__ import annotations

import os

from .compat import bokeh_ws_nodelay, panel_dispatch, panel_mathjax


def install() -> None:
    """Apply the transport settings the environment asks for (both on by default).

    Examples
    --------
    >>> install()
    """
    if os.environ.get("IMC_TCP_NODELAY", "1") != "0":
        bokeh_ws_nodelay.install()
    if os.environ.get("IMC_COALESCE_WRITES", "1") != "0":
        panel_dispatch.install()
    panel_mathjax.install()
