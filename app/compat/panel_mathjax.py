"""Load BokehJS's MathJax bundle only for a page whose text panes hold TeX for it.

What it fixes
    Panel adds ``bokeh-mathjax.min.js`` (1.8 MB, a third of the page's JavaScript) to every page that
    holds any Panel HTML model, i.e. any Markdown or HTML pane, because such a pane *may* contain TeX
    (``_panel_use_mathjax``: "may need MathJax"). The dashboard typesets its formulas with KaTeX
    (LaTeX panes); its Markdown and HTML panes hold no TeX. Loading, compiling and running the bundle
    cost a page load about a quarter of a second in Chromium on the benchmark machine (A/B in
    docs/performance.md). With the patch a page loads the bundle only if one of its Panel HTML models
    has math enabled and its text holds a TeX delimiter (``$$``, ``\\(``, ``\\[``) when the page is
    served; a pane that receives TeX only later shows it as text. Panel has no public switch for it.
Written against
    Panel 1.9.4 (``panel/io/resources.py``: ``bundle_resources`` calls the module's
    ``_panel_use_mathjax(roots)`` and Bokeh's ``_any``).
Without it
    Every page load fetches and runs the MathJax bundle.
Test that fails without it
    ``tests/app/test_page_load.py::test_the_page_loads_no_mathjax``.
"""

from __future__ import annotations

from typing import Any

from .gate import applies, replace_once

#: Marker on the replacement, so that installing twice replaces once.
MARKER = "_imc_mathjax_only_for_tex"
#: What MathJax's TeX input finds by default (display and inline delimiters).
TEX_DELIMITERS = ("$$", "\\(", "\\[")

ACTIVE = applies("panel_mathjax", "panel", "every page loads BokehJS's MathJax bundle (1.8 MB)")


def install() -> bool:
    """Replace Panel's MathJax test for HTML models (idempotent); whether it is replaced now."""
    if not ACTIVE:
        return False
    from panel.io import resources
    from panel.models.markup import HTML as PanelHTML

    def needs_mathjax(obj: Any) -> bool:
        text = str(getattr(obj, "text", "") or "")
        return not getattr(obj, "disable_math", False) and any(d in text for d in TEX_DELIMITERS)

    def only_for_tex(_panel_test: Any) -> Any:
        def panel_use_mathjax(roots: Any) -> bool:
            """Whether a Panel HTML model among ``roots`` holds TeX that MathJax would render."""
            return bool(resources._any(roots, lambda obj: isinstance(obj, PanelHTML) and needs_mathjax(obj)))

        return panel_use_mathjax

    replace_once(resources, "_panel_use_mathjax", MARKER, only_for_tex)
    return True
