"""Browser-side fixes for BokehJS and Panel, installed into each served document.

Unchanged stylesheets
---------------------

BokehJS (3.x) rewrites the text of every renderer's position ``<style>`` element at every paint,
even when it is unchanged (``InlineStyleSheet._update``). Each rewrite invalidates the page's styles,
and the next CSS lookup of a visual (text and fill colours, which Bokeh reads from CSS custom
properties at every paint) forces a full style recalculation: about 95 of them per λ change on this
dashboard, 40-60 ms of the browser's main thread. Skipping writes that change nothing leaves the
result identical and the work per change about a third smaller (measured with Chromium's
Performance metrics: 183 -> 128 ms main-thread time per change, 82 -> 24 style recalculations).

Legends rebuilt at every data change
------------------------------------
A BokehJS legend rebuilds its items (DOM elements and one new canvas per item) whenever any model
reachable from its items changes, and that includes the data sources of the renderers it labels:
every λ change rebuilt the sixteen items of the dashboard's five legends. The rebuild now runs only
when what the items show changed (their labels, visibility or renderers) or the legend was
re-rendered; the glyphs beside the labels are repainted at every paint as before. On the slower
development machine, applying a λ change's patch in the page took 21.8 -> 10.6 ms (median), and the
browser benchmark's step went from median 105-112 / p95 144-159 ms to 87 / 129-132 ms.

Off-screen plots painted when they come into view
-------------------------------------------------
A λ change updates eight figures, and BokehJS repaints all of them at once, including those
scrolled out of view (at 1280×720 most of the page is below the fold). A figure that has been
painted and lies more than 200 px outside the viewport now keeps its data change pending and
repaints when it scrolls into view (an ``IntersectionObserver`` per figure); printing paints every
pending figure first. Layout-driven paints (a resize) are unchanged. On development machine C
(Chromium 156), with the patch switched on and off at alternate λ changes of one page, the main
thread's work per change (Chromium's Performance metrics) went from 141 to 114 ms and from 199 to
170 ms in two runs. The latency to the setpoint plot is unchanged (it is painted first either way);
during a fast drag the page re-renders every 108-122 ms instead of 126-159 ms.

One history entry for the dashboard
-----------------------------------
Panel's location sync writes the shareable URL with ``history.pushState`` at every change: a λ drag
left one history entry per server update (about 180 for a 3 s drag), and since Panel does not
listen to ``popstate``, Back only changed the address bar, not the dashboard. Changes of the query
string on the same page now replace the current entry: the address bar always holds the state's
link, and Back leaves the dashboard.
"""

from __future__ import annotations

from bokeh.document import Document
from bokeh.events import DocumentReady
from bokeh.models import CustomJS


def _patch_prototype_once(module: str, view: str, marker: str, body: str) -> str:
    """JS that runs ``body`` once per page with ``proto`` bound to ``Bokeh.require(module)[view].prototype``.

    ``marker`` is set on the prototype afterwards; a BokehJS without that module or class keeps its
    own behaviour (the UI tests check each patch is live, which is the signal after an upgrade).
    """
    return f"""
try {{
  const proto = Bokeh.require("{module}").{view}.prototype;
  if (!proto.{marker}) {{
{body}
    proto.{marker} = true;
  }}
}} catch (err) {{
  // A BokehJS without this structure: it keeps its own behaviour.
}}
"""


#: Marker set on the patched prototype, so that the patch is applied once per page.
PATCH_MARKER = "__imc_unchanged_css_skipped"

SKIP_UNCHANGED_CSS_JS = _patch_prototype_once("core/dom", "InlineStyleSheet", PATCH_MARKER, """
    const update = proto._update;
    proto._update = function (css) {
      if (this.el.textContent !== css) {
        update.call(this, css);
      }
    };""")

#: Marker set on the patched ``LegendView`` prototype.
LEGEND_MARKER = "__imc_legend_items_kept"

KEEP_UNCHANGED_LEGEND_ITEMS_JS = _patch_prototype_once("models/annotations/legend", "LegendView", LEGEND_MARKER, """
    const render_items = proto._render_items;
    const shown = (view) => JSON.stringify(view.model.items.map((item) => [
      item.id, item.visible, item.get_labels_list_from_label_prop(), item.renderers.map((r) => r.id)]));
    proto._render_items = function () {
      const now = shown(this);
      const entries = this.entries;
      if (now === this.__imc_shown && entries != null && entries.length > 0 &&
          entries.every((entry) => entry.el.parentNode === this.grid_el)) {
        for (const entry of entries) {
          this._toggle_inactive(entry);  // a renderer hidden or shown from elsewhere
        }
        return;
      }
      render_items.call(this);
      this.__imc_shown = now;
    };""")

#: Marker set on the patched ``PlotView`` prototype.
OFFSCREEN_MARKER = "__imc_offscreen_paint_deferred"
#: How far outside the viewport a figure still counts as in view (it is painted ahead of scrolling).
OFFSCREEN_MARGIN_PX = 200

PAINT_WHEN_VISIBLE_JS = _patch_prototype_once("models/plots/plot_canvas", "PlotView", OFFSCREEN_MARKER, f"""
    const {{paint, repaint}} = proto;
    const pending = new Set();  // figures whose repaint waits for them to come into view
    const paint_now = (view) => {{
      pending.delete(view);
      if (!view.is_destroyed) {{
        repaint.call(view);
      }}
    }};
    const watch = (view) => {{  // keeps view.__imc_offscreen up to date
      if (view.__imc_observer === undefined && typeof IntersectionObserver !== "undefined") {{
        view.__imc_observer = new IntersectionObserver((entries) => {{
          view.__imc_offscreen = !entries[entries.length - 1].isIntersecting;
          if (!view.__imc_offscreen && pending.has(view)) {{
            paint_now(view);
          }}
        }}, {{rootMargin: "{OFFSCREEN_MARGIN_PX}px"}});
        view.__imc_observer.observe(view.el);
      }}
    }};
    proto.paint = function () {{  // every paint, the first one after layout included
      paint.call(this);
      watch(this);
    }};
    const {{Plot}} = Bokeh.require("models/plots/plot");
    for (const doc of Bokeh.documents) {{  // the figures painted before this patch
      for (const model of doc.all_models) {{
        const view = model instanceof Plot ? Bokeh.index.find_one(model) : null;
        if (view != null) {{
          watch(view);
        }}
      }}
    }}
    proto.repaint = function () {{  // the repaint a change requests
      if (this.__imc_offscreen === true) {{
        pending.add(this);
        return;
      }}
      repaint.call(this);
    }};
    const remove = proto.remove;
    proto.remove = function () {{
      this.__imc_observer?.disconnect();
      pending.delete(this);
      remove.call(this);
    }};
    window.addEventListener("beforeprint", () => {{
      for (const view of [...pending]) {{
        paint_now(view);
      }}
    }});""")

#: Marker set on ``window.history`` once its ``pushState`` replaces same-page query changes.
HISTORY_MARKER = "__imc_query_replaces_entry"

REPLACE_QUERY_CHANGES_JS = f"""
const history = window.history;
if (!history.{HISTORY_MARKER}) {{
  const push = history.pushState.bind(history);
  const replace = history.replaceState.bind(history);
  history.pushState = function (state, title, url) {{
    try {{
      const next = new URL(url, window.location.href);
      if (next.origin === window.location.origin && next.pathname === window.location.pathname) {{
        return replace(state, title, url);
      }}
    }} catch (err) {{
      // Not a URL this page can parse: the browser's own behaviour.
    }}
    return push(state, title, url);
  }};
  history.{HISTORY_MARKER} = true;
}}
"""


def install_fixes(doc: Document) -> None:
    """Apply the browser-side fixes when ``doc`` is ready in the page."""
    code = SKIP_UNCHANGED_CSS_JS + KEEP_UNCHANGED_LEGEND_ITEMS_JS + PAINT_WHEN_VISIBLE_JS + REPLACE_QUERY_CHANGES_JS
    doc.js_on_event(DocumentReady, CustomJS(code=code))
