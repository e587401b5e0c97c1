"""Browser-side fixes for BokehJS and Panel, installed into each served document.

The fixes themselves (JavaScript patches of BokehJS prototypes and of ``history.pushState``) live in
:mod:`app.compat`, one module each, with what they fix; this module puts the ones that apply to the
installed versions into a document.
"""

from __future__ import annotations

from bokeh.document import Document
from bokeh.events import DocumentReady
from bokeh.models import CustomJS

from .compat import (
    bokehjs_decimal_comma,
    bokehjs_legend,
    bokehjs_offscreen,
    bokehjs_style_reads,
    bokehjs_stylesheet,
    panel_history,
)

#: The browser-side patches, in the order they run.
PATCHES = (bokehjs_stylesheet, bokehjs_style_reads, bokehjs_legend, bokehjs_offscreen, panel_history,
           bokehjs_decimal_comma)

#: Markers each patch sets in the page once it is live (the UI tests wait for them).
PATCH_MARKER = bokehjs_stylesheet.MARKER
LEGEND_MARKER = bokehjs_legend.MARKER
OFFSCREEN_MARKER = bokehjs_offscreen.MARKER
STYLE_READS_MARKER = bokehjs_style_reads.MARKER
FONT_SIZE_MARKER = bokehjs_style_reads.FONT_MARKER
HISTORY_MARKER = panel_history.MARKER
DECIMAL_COMMA_MARKER = bokehjs_decimal_comma.MARKER


def install_fixes(doc: Document) -> None:
    """Apply the browser-side fixes when ``doc`` is ready in the page.

    Examples
    --------
    >>> doc = Document()
    >>> install_fixes(doc)
    """
    code = "".join(patch.JS for patch in PATCHES if patch.ACTIVE)
    if code:
        doc.js_on_event(DocumentReady, CustomJS(code=code))
