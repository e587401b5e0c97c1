"""BokehJS: a figure scrolled out of view takes in its new data and repaints when it comes into view.

What it fixes
    A λ change updates eight figures, and BokehJS repaints all of them at once, including those
    scrolled out of view (at 1280×720 most of the page is below the fold). Before that, each of their
    line renderers takes in the new data six times over (its glyph and its selection, hover, muted...
    variants: ``GlyphRendererView.update_data``). A figure that has been painted and lies more than
    :data:`MARGIN_PX` outside the viewport now keeps its renderers' data changes and its repaint
    pending; when it scrolls into view (an ``IntersectionObserver`` per figure) its renderers take in
    the data the page holds then, and it repaints. Printing does that for every pending figure first.
    The data sources themselves (what the page holds) change at once. Layout-driven paints (a resize)
    are unchanged. Figures: docs/performance.md.
Written against
    BokehJS 3.9.2 (``models/plots/plot_canvas``: ``PlotView.prototype.paint``, ``.repaint``,
    ``.remove``, ``.is_destroyed``; ``models/plots/plot``: ``Plot``; ``Bokeh.index.find_one``;
    ``models/renderers/glyph_renderer``: ``GlyphRendererView.prototype.update_data(indices)`` (a
    promise; without ``indices`` it takes in all the data), ``.plot_view``).
Without it
    Every λ change updates and repaints the figures below the fold too.
Test that fails without it
    ``tests/ui/test_ui_dashboard.py::test_offscreen_plots_repaint_when_scrolled_into_view``.
"""
from .bokehjs import gated_prototype_patch

#: How far outside the viewport a figure still counts as in view (it is painted ahead of scrolling).
MARGIN_PX = 200

# MARKER: set on the patched ``PlotView`` prototype; ACTIVE: whether the version gate lets it apply.
MARKER, ACTIVE, JS = gated_prototype_patch(
    "bokehjs_offscreen", "every change updates and repaints the figures out of view",
    "models/plots/plot_canvas", "PlotView", "__imc_offscreen_paint_deferred", f"""
    const {{paint, repaint}} = proto;
    const renderer = Bokeh.require("models/renderers/glyph_renderer").GlyphRendererView.prototype;
    const update_data = renderer.update_data;
    const pending = new Set();  // figures whose repaint waits for them to come into view
    const paint_now = (view) => {{
      pending.delete(view);
      const stale = view.__imc_stale_renderers;  // renderers whose data change waits too
      view.__imc_stale_renderers = undefined;
      const updates = [...(stale ?? [])].filter((r) => !r.is_destroyed).map((r) => update_data.call(r));
      Promise.all(updates).then(() => {{
        if (!view.is_destroyed) {{
          repaint.call(view);
        }}
      }});
    }};
    renderer.update_data = function (indices) {{  // a data change; all of it is taken in later
      const view = this.plot_view;
      if (view != null && view.__imc_offscreen === true) {{
        (view.__imc_stale_renderers ??= new Set()).add(this);
        pending.add(view);
        return Promise.resolve();
      }}
      return update_data.call(this, indices);
    }};
    const watch = (view) => {{  // keeps view.__imc_offscreen up to date
      if (view.__imc_observer === undefined && typeof IntersectionObserver !== "undefined") {{
        view.__imc_observer = new IntersectionObserver((entries) => {{
          view.__imc_offscreen = !entries[entries.length - 1].isIntersecting;
          if (!view.__imc_offscreen && pending.has(view)) {{
            paint_now(view);
          }}
        }}, {{rootMargin: "{MARGIN_PX}px"}});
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
