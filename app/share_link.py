"""The shareable link: the session's state mirrored in the address bar's query string, and read back from it.

Every parameter of :data:`app.state.URL_NAMES` is in the query string, so a copied address reopens the
same tuning; the Implementation section's settings (limits, anti-windup, b, c, noise...) are in its
``impl`` value (:func:`implementation_text`), Your PID's in its ``pid`` value. These functions take
what they use (the state, the settings, a way to show a message beside a control) and keep nothing
themselves: each session's dashboard calls them with its own objects.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from typing import Any

import panel as pn
import param
from panel.io.state import set_curdoc

import imccore as ic

from .implementation import ImplementationSettings, YourPIDEntry
from .state import MANUAL, URL_NAMES, DashboardState, check_value

#: ``show_error(control name, text)``: a message beside that control (``"general"``: the page-level alert).
ShowError = Callable[[str, str], None]


#: In a server session the address bar follows the state this long after a change (at most one write
#: per interval, always of the latest state): a λ drag writes the link every 0.3 s, not at every update.
LINK_DELAY_MS = 300


def sync(state: DashboardState, show_error: ShowError) -> None:
    """Mirror ``state`` in the URL of a server session (nothing outside one).

    The link's values are in the state when this returns (before the first evaluation); values the
    state rejects are shown beside their controls (:func:`apply_link_values`). Once the browser is
    connected, every synced parameter is written to the address bar (:func:`write_full_url`), and
    again :data:`LINK_DELAY_MS` after each change (:class:`LinkWriter`).

    Panel's ``Location.sync`` is not used: it writes the query string at every change, and the
    browser then sends the new address back (one more message for the server and the page per λ
    update, during a drag too).

    Examples
    --------
    >>> from app.state import DashboardState
    >>> sync(DashboardState(), lambda name, text: None)  # outside a server session: nothing to do
    """
    doc = pn.state.curdoc
    location = pn.state.location
    if doc is None or not doc.session_context or location is None:
        return
    apply_link_values(state, link_values(state, location.query_params), show_error)
    writer = LinkWriter(state, doc)
    state.param.watch(writer.changed, list(URL_NAMES))
    pn.state.onload(writer.write)


def link_values(state: DashboardState, query: dict[str, Any]) -> dict[str, Any]:
    """The state's values in ``query`` (Panel's parsed query string), as their parameters read them.

    Keys are :data:`URL_NAMES`' values. A value its parameter cannot read stays as it is, for
    :func:`apply_link_values` to report; values equal to the state's are left out.

    Examples
    --------
    >>> from app.state import DashboardState
    >>> from panel.util import parse_query
    >>> link_values(DashboardState(), parse_query("?lam=2.5&K=oops&tau=10.0&unknown=1"))
    {'K': 'oops', 'lam': 2.5}
    """
    values = {}
    for name, key in URL_NAMES.items():
        if key not in query:
            continue
        raw = query[key]
        try:
            value = state.param[name].deserialize(raw)
        except Exception:  # noqa: BLE001 - any parser's error: the raw text goes on to be reported
            value = raw
        try:
            equal = bool(value == getattr(state, name))
        except Exception:  # noqa: BLE001 - values that do not compare (arrays) count as changed
            equal = False
        if not equal:
            values[name] = value
    return dict(sorted(values.items()))


class LinkWriter:
    """Writes a session's link to its address bar :data:`LINK_DELAY_MS` after a change, always the latest.

    Changes within the delay share one write; it runs in the session's document's IOLoop.
    """

    def __init__(self, state: DashboardState, doc: Any) -> None:
        self.state = state
        self.doc = doc
        self.pending = False

    def changed(self, *events: Any) -> None:
        """A synced parameter changed: write the link once the delay is over (if not already due)."""
        if not self.pending:
            self.pending = True
            self.doc.add_timeout_callback(self._write_due, LINK_DELAY_MS)

    def _write_due(self) -> None:
        self.pending = False
        with set_curdoc(self.doc):
            self.write()

    def write(self) -> None:
        """Write every synced parameter to the address bar now."""
        write_full_url(self.state)


def write_full_url(state: DashboardState) -> None:
    """Put every synced parameter in the address bar once the browser is connected.

    The browser's own URL (possibly a short shared link) replaces the query string on load, and
    Panel then only adds parameters as they change; writing them all makes any copied link complete.
    """
    location = pn.state.location
    if location is None:
        return
    query: dict[str, Any] = link_query(state)  # Panel annotates each keyword as a Mapping
    location.update_query(**query)


def link_query(state: DashboardState) -> dict[str, str]:
    """The query string's values for ``state``: each synced parameter serialized, keyed by its URL name.

    Examples
    --------
    >>> from app.state import DashboardState
    >>> query = link_query(DashboardState(lam=2.5))
    >>> query["lam"], query["model"]
    ('2.5', 'fopdt')
    """
    query: dict[str, str] = {}
    for name, key in URL_NAMES.items():
        value = state.param[name].serialize(getattr(state, name))
        query[key] = value if isinstance(value, str) else json.dumps(value)
    return query


def apply_link_values(state: DashboardState, values: dict[str, Any], show_error: ShowError) -> None:
    """Apply the link's values one by one; report those the state rejects beside their controls.

    Examples
    --------
    >>> from app.state import DashboardState
    >>> s, said = DashboardState(), {}
    >>> apply_link_values(s, {"K": 3.0, "theta": -1.0}, said.__setitem__)
    >>> s.K, sorted(said)
    (3.0, ['theta'])
    """
    good, bad = {}, {}
    for name, value in values.items():
        try:
            check_value(state, name, value)
        except (ic.ParameterError, ValueError) as err:
            bad[name] = f"from the link: {err}"
        else:
            good[name] = value
    if good:
        state.param.update(**good)
    for name, text in bad.items():
        show_error(name, text)


def restore_your_pid(state: DashboardState, your_pid: YourPIDEntry, show_error: ShowError) -> None:
    """Your PID's fields from a shared link's ``pid`` value; a missing or bad one is said beside the rule."""
    text = state.your_pid
    if text:
        try:
            your_pid.restore(text)
        except ic.ParameterError as err:
            show_error("rule", f"from the link: {err}; Your PID shows Kc = 1, τI = 10 s instead")
            state.param.update(your_pid=your_pid.link_text())
        return
    if state.rule == MANUAL:
        show_error("rule", "the link has no Your PID settings (pid=…): showing Kc = 1, τI = 10 s; "
                           "enter yours below")


#: The Implementation section's settings the link holds (each one that differs from its default).
IMPLEMENTATION_NAMES = ("sp_step", "load_step", "out_step", "u0", "u_min", "u_max", "rate_limit", "antiwindup", "tt",
                        "b", "c", "noise", "noise_seed", "meas_filter", "meas_filter_order")


def implementation_text(settings: ImplementationSettings) -> str:
    """The link's ``impl`` value: the settings that differ from their defaults, ``name=value;...`` (empty: none).

    Numbers are written exactly (the shortest text that reads back as the same float); ``none`` is an
    optional setting switched off.

    Examples
    --------
    >>> from app.implementation import ImplementationSettings
    >>> implementation_text(ImplementationSettings(u_max=1.6, b=0.5, antiwindup="clamping"))
    'u_max=1.6;antiwindup=clamping;b=0.5'
    """
    parts = []
    for name in IMPLEMENTATION_NAMES:
        value = getattr(settings, name)
        if value != settings.param[name].default:
            parts.append(f"{name}={'none' if value is None else value if isinstance(value, str) else repr(value)}")
    return ";".join(parts)


def _parse_setting(settings: ImplementationSettings, name: str, raw: str) -> Any:
    """One ``name=value`` of the ``impl`` value as the setting's type (checked by the settings when set)."""
    if name == "antiwindup":
        return raw
    if raw == "none" and name not in ("noise_seed", "meas_filter_order"):
        return None
    try:
        return int(raw) if name in ("noise_seed", "meas_filter_order") else float(raw)
    except ValueError:
        raise ic.ParameterError(name, raw, "must be a number") from None


def restore_implementation(text: str, settings: ImplementationSettings, show_error: ShowError) -> None:
    """Set the Implementation section from a link's ``impl`` value; a setting not in it takes its default.

    A setting the section rejects (or a name it does not have) keeps its default and is said in the
    page-level message; the others are set.

    Examples
    --------
    >>> from app.implementation import ImplementationSettings
    >>> s, said = ImplementationSettings(), {}
    >>> restore_implementation("u_max=1.6;b=2;c=0", s, said.__setitem__)
    >>> s.u_max, s.b, s.c
    (1.6, 1.0, 0.0)
    >>> said["general"][:61]
    'from the link: b = 2.0 is not allowed: must be >= 0 and <= 1 '

    """
    values = {name: settings.param[name].default for name in IMPLEMENTATION_NAMES}
    errors: list[str] = []
    for part in filter(None, str(text).split(";")):
        name, sep, raw = part.partition("=")
        try:
            if not sep or name not in values:
                raise ic.ParameterError("impl", part, "must be name=value with a name of " + ", ".join(values))
            values[name] = _parse_setting(settings, name, raw.strip())
        except ic.ParameterError as err:
            errors.append(str(err))
    with param.parameterized.batch_call_watchers(settings):
        settings.param.update(u_min=None, u_max=None)  # either limit may be set first
        for name, value in values.items():
            try:
                settings.set(name, value)
            except ic.ParameterError as err:
                errors.append(str(err))
    if errors:
        show_error("general", f"from the link: {'; '.join(errors)} (the Implementation section keeps its default)")
