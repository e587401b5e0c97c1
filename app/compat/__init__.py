"""Every change this project makes to the internals of Panel, Bokeh, BokehJS and Tornado.

One module per patch; each says what it fixes, the upstream version it was written against, what
happens without it and the test that fails without it. Each is gated (:mod:`app.compat.gate`): on a
Panel or Bokeh version outside the tested range, or when ``IMC_COMPAT_OFF`` names it, the patch is
skipped with one warning line and the framework's own behaviour stays.

Server side, process-wide (``app.transport.install``, ``deploy/server_setup.py``):
:mod:`~app.compat.bokeh_ws_nodelay`, :mod:`~app.compat.panel_dispatch`, :mod:`~app.compat.panel_mathjax`,
:mod:`~app.compat.session_gc`.
Per widget or pane (mixins of :mod:`app.guard` and :mod:`app.panes`):
:mod:`~app.compat.panel_events`, :mod:`~app.compat.panel_debounce`,
:mod:`~app.compat.panel_callback_registry`, :mod:`~app.compat.panel_text_update`.
In the browser (JavaScript installed by :mod:`app.browser`): :mod:`~app.compat.bokehjs_stylesheet`,
:mod:`~app.compat.bokehjs_style_reads`, :mod:`~app.compat.bokehjs_legend`, :mod:`~app.compat.bokehjs_offscreen`,
:mod:`~app.compat.panel_history`.
"""
