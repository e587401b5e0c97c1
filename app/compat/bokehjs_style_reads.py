"""BokehJS: a figure's paint reads no computed style, so it forces no style recalculation.

What it fixes
    At every paint BokehJS asks the browser's computed style of each visual (line, fill, text, hatch)
    for CSS custom properties that could override it (``--bk-line-color``, ``--bk-major-label-text-font``
    and so on: ``VisualProperties._get_css_value``, 6 to 10 lookups per visual), and each figure for its
    font size (``PlotView.base_font_size``). That is about 1300 ``getComputedStyle`` lookups per λ
    change on this dashboard, and after any DOM change in the same frame (a position stylesheet, the
    headline strip, a legend) each lookup forces Chromium to recalculate the page's styles first.
    Neither Bokeh, Panel nor this app sets any of those custom properties (the UI test below checks
    every stylesheet in the page), so the lookups always answered "not set": the patch answers that
    without asking. A figure's font size is read once per layout (``PlotView._update_layout``), not at
    every paint. What is painted is unchanged. Figures: docs/performance.md.
Written against
    BokehJS 3.9.2 (``core/visuals/visual``: ``VisualProperties.prototype._get_css_value(name)``;
    ``models/plots/plot_canvas``: ``PlotView.prototype.base_font_size`` (a getter),
    ``._update_layout``).
Without it
    About 1300 computed-style lookups per λ change, 25-35 ms of forced style recalculation in Chromium
    on the benchmark machine.
Tests that fail without it
    ``tests/ui/test_ui_dashboard.py::test_figures_read_no_computed_style_while_painting``; the premise
    (no ``--bk-*`` visual property in any stylesheet of the page) is
    ``tests/ui/test_ui_dashboard.py::test_no_stylesheet_sets_bokeh_visual_properties``.
"""
from .bokehjs import gated_prototype_patch, prototype_patch

#: The visual properties ``_get_css_value`` looks up, as ``--bk-<prefix><name>``: what the premise
#: test searches every stylesheet of the page for.
VISUAL_NAMES = ("line-color", "line-alpha", "line-width", "line-join", "line-cap", "line-dash",
                "line-dash-offset", "fill-color", "fill-alpha", "hatch-color", "hatch-alpha", "hatch-scale",
                "hatch-pattern", "hatch-weight", "text-color", "text-outline-color", "text-outline-width",
                "text-alpha", "text-font", "text-font-size", "text-font-style", "text-align", "text-baseline",
                "line-height")

#: Marker of the patched figure prototype (``PlotView``), set after the visuals' patch.
FONT_MARKER = "__imc_font_size_per_layout"

# MARKER: set on the patched ``VisualProperties`` prototype; ACTIVE: whether the version gate lets it apply.
MARKER, ACTIVE, _VISUALS_JS = gated_prototype_patch(
    "bokehjs_style_reads", "every paint forces style recalculations in the browser",
    "core/visuals/visual", "VisualProperties", "__imc_css_visuals_unset", """
    proto._get_css_value = function (name) {
      return "";
    };""")

JS = _VISUALS_JS + prototype_patch("models/plots/plot_canvas", "PlotView", FONT_MARKER, """
    const read = Object.getOwnPropertyDescriptor(proto, "base_font_size").get;
    Object.defineProperty(proto, "base_font_size", {
      configurable: true,
      get() {
        if (this.__imc_base_font_size === undefined) {
          this.__imc_base_font_size = read.call(this);
        }
        return this.__imc_base_font_size;
      },
    });
    const update_layout = proto._update_layout;
    proto._update_layout = function () {
      this.__imc_base_font_size = undefined;
      return update_layout.call(this);
    };""")
