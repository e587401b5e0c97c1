"""Text panes whose updates send only their text.

Panel re-sends every property of a text pane (layout, styles, stylesheets, with the design's
modifiers recomputed) each time its ``object`` changes. The dashboard's panes change only their
text on an update, a dozen times per slider change in every session, so these panes send just
``text``; any other parameter change still goes through Panel's normal path. Sending the whole
property set also swapped each pane's stylesheet models on its first update, which made Bokeh
recompute the whole document's model graph (about 0.1 s per pane).
"""

from __future__ import annotations

from typing import Any

import panel as pn


class _TextOnlyUpdate:
    """Mixin for Panel text panes: on a new ``object``, update the model's ``text`` alone."""

    def _update(self, ref: str, model: Any) -> None:
        props = self._process_param_change({"object": self.object})  # type: ignore[attr-defined]
        model.update(text=props["text"])


class HTML(_TextOnlyUpdate, pn.pane.HTML):
    """:class:`panel.pane.HTML` that sends only its text on an update."""


class Markdown(_TextOnlyUpdate, pn.pane.Markdown):
    """:class:`panel.pane.Markdown` that sends only its rendered text on an update."""


class LaTeX(_TextOnlyUpdate, pn.pane.LaTeX):
    """:class:`panel.pane.LaTeX` that sends only its text on an update."""


class Alert(_TextOnlyUpdate, pn.pane.Alert):
    """:class:`panel.pane.Alert` that sends only its rendered text on an update."""
