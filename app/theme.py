"""Colours, sizes and the stylesheet shared by every view.

The palette is Okabe & Ito's (2008) colour-blind-safe set; line styles repeat the distinction
between the PID loop and the ideal IMC loop so the plots also read in grey scale.
"""

from __future__ import annotations

import html

#: Okabe-Ito colours by name.
OKABE_ITO = {
    "black": "#000000",
    "orange": "#E69F00",
    "sky": "#56B4E9",
    "green": "#009E73",
    "yellow": "#F0E442",
    "blue": "#0072B2",
    "vermillion": "#D55E00",
    "purple": "#CC79A7",
}

PID_COLOR = OKABE_ITO["blue"]
IMC_COLOR = OKABE_ITO["vermillion"]
REFERENCE_COLOR = "#7f7f7f"
#: Colours of the rules overlaid for comparison, in order.
COMPARE_COLORS = (OKABE_ITO["orange"], OKABE_ITO["green"], OKABE_ITO["purple"], OKABE_ITO["sky"], OKABE_ITO["black"])

ACCENT = OKABE_ITO["blue"]
PLOT_HEIGHT = 210
SIDEBAR_WIDTH = 310

#: Inline styles (inherited into the panes' shadow DOM) of messages beside controls.
ERROR_STYLE = {"color": "#b00020", "font-size": "0.85em"}
HINT_STYLE = {"color": "#555555", "font-size": "0.82em"}
WARNING_STYLE = {"color": "#8a5a00", "font-size": "0.85em"}
#: Stylesheet of Markdown panes used as one-line messages (no paragraph margins).
TIGHT_CSS = "p { margin: 2px 0; }"

#: Stylesheet of the HTML tables (parameters, margins, metrics, presets).
TABLE_CSS = """
table { width: 100%; border-collapse: collapse; font-size: 0.92em; }
td, th { padding: 2px 6px; border-bottom: 1px solid #e6e6e6; text-align: left; vertical-align: top; }
th { font-weight: 600; color: #333; }
td.num { text-align: right; font-variant-numeric: tabular-nums; font-family: ui-monospace, monospace; }
.imc-note { color: #666; font-size: 0.85em; font-family: sans-serif; }
p.imc-error { color: #b00020; }
"""

#: Stylesheets that keep a widget's parts in the page's own paint layer. noUiSlider (BokehJS's sliders)
#: gives its track and handle ``will-change: transform`` and ``backface-visibility: hidden`` and Choices.js
#: its dropdown ``will-change``: each becomes a composited layer of its own, and every element
#: painted over one of them must then be composited too. Chromium then assigns the page's layers again
#: ("Layerize") at every frame a plot repaints in, for 30 sliders' and dropdowns' layers that never move.
#: In place they cost one repaint of a slider's few pixels while it is dragged.
FLAT_SLIDER_CSS = ".noUi-connect, .noUi-origin { will-change: auto; } .noUi-handle { backface-visibility: visible; }"
FLAT_CHOICES_CSS = (":host .choices__list--dropdown, :host .choices__list[aria-expanded], "
                    ":host .choices__list--dropdown .choices__list { will-change: auto; }")

#: Stylesheet for the unstable-loop badge (a pane's ``stylesheets``).
BADGE_CSS = """
:host { width: 100%; }
.imc-badge { display: inline-block; padding: 4px 12px; border-radius: 12px; font-weight: 600; }
.imc-badge.ok { background: #e3f2ec; color: #00573f; }
.imc-badge.bad { background: #fde7e1; color: #8c2a00; border: 1px solid #D55E00; }
"""


def message_pane(kind: str, text: str = "", css: tuple[str, ...] = (), **kw: object):
    """A small Markdown message: ``kind`` is ``"error"``, ``"hint"`` or ``"warning"``."""
    from . import panes

    style = {"error": ERROR_STYLE, "hint": HINT_STYLE, "warning": WARNING_STYLE}[kind]
    kw.setdefault("margin", (0, 10))
    return panes.Markdown(text, styles=dict(style), stylesheets=[TIGHT_CSS], css_classes=[f"imc-{kind}", *css],
                          **kw)


def table_pane(text: str = "", css: tuple[str, ...] = (), **kw: object):
    """An HTML pane styled for the parameter / margin / metric tables."""
    from . import panes

    kw.setdefault("margin", (0, 5))
    return panes.HTML(text, stylesheets=[TABLE_CSS], css_classes=["imc-table", *css], sizing_mode="stretch_width",
                      **kw)


#: A view's box: a plain Column styled as a card (a Panel Card costs a session about four times the
#: memory of a Column, for a header and a collapse button these views do not use).
BOX_STYLES = {"border": "1px solid #dfe3e8", "border-radius": "6px", "background": "#ffffff"}
BOX_TITLE_CSS = """
:host { width: 100%; }
.imc-box-title { font-size: 1.02em; font-weight: 600; padding: 3px 8px; border-bottom: 1px solid #dfe3e8;
                 background: #f7f9fb; border-radius: 6px 6px 0 0; }
"""


def box_title(title: str):
    """The title strip of a :func:`box`."""
    from . import panes

    return panes.HTML(f'<div class="imc-box-title">{html.escape(title)}</div>', stylesheets=[BOX_TITLE_CSS],
                      sizing_mode="stretch_width", margin=0)


def box(title: str, *objects: object, css: str, flex: str = "1 1 auto", skip_offscreen: int | None = None,
        own_layer: bool = False, **kw: object):
    """A view in a bordered box, with an optional title strip.

    ``skip_offscreen`` (a height in pixels) lets the browser skip the box's style, layout and paint
    while it is out of view (CSS ``content-visibility: auto``), the height standing in for it until it
    has been shown once. For boxes below the first screen: a page load and every update then render
    only what is in view (see docs/performance.md). Chromium counts a box within one and a half
    viewports of the screen as in view, so that does not skip the boxes just below the first screen.

    ``own_layer`` paints the box in a compositing layer of its own (``will-change: transform``). For a
    box with many paint chunks (a table widget) that the browser paints at every frame: Chromium then
    assigns the page's layers ("Layerize") without testing each of the box's chunks for overlap with
    the figures' canvas layers above it. On the comparison table that cut Layerize from about 50 to
    12 ms per λ change (docs/performance.md).
    """
    import panel as pn

    head = [box_title(title)] if title else []
    styles = {"flex": flex, **BOX_STYLES}
    if skip_offscreen is not None:
        styles |= {"content-visibility": "auto", "contain-intrinsic-size": f"auto {skip_offscreen}px"}
    if own_layer:
        styles |= {"will-change": "transform"}
    return pn.Column(*head, *objects, sizing_mode="stretch_width", css_classes=[css, "imc-box"],
                     styles=styles, margin=(5, 5), **kw)

#: Styles added to the plot and card boxes while they show a state that is not the controls' (see STALE_CSS).
STALE_STYLES = {"opacity": "0.45", "filter": "grayscale(1)"}
FRESH_STYLES = {"opacity": "1", "filter": "none"}
STALE_CSS = """
:host { width: 100%; }
.imc-stale-banner { background: #fff4d6; border: 1px solid #E69F00; border-radius: 6px; padding: 4px 10px;
                    color: #5c3d00; font-size: 0.92em; }
"""
