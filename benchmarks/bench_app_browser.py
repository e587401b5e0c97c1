"""Browser latency of the dashboard: a λ slider change in Chromium to the re-rendered setpoint plot.

The app is served in-process; Debian's Chromium (Playwright) loads it. In the page, the λ slider's
BokehJS model is changed exactly as a drag changes it, and the time runs until the setpoint
ColumnDataSource has received the server's new data and the animation frame in which BokehJS repaints
has run (the plot is painted). Two measurements:

* steps: one change at a time, waiting for each re-render (median / p95; target p95 <= 100 ms);
* first plot: from the page request (navigation start) to the first painted frame after the setpoint
  plot's data arrived, in a fresh browser context each time (no cache; median of ``--loads``;
  target < 3 s on the benchmark machine), with where the time goes: the server's response (it builds
  the session's document first), the scripts and styles loaded, the document built by BokehJS, and
  when the views below the first screen (held back from the first document) are in. The next load
  starts after that, so that each load meets an idle server;
* drag: a change every 16 ms for a few seconds (a fast drag); counts the plot updates during the
  drag and the delay from the last change to the plot showing the last value. That delay staying
  near one step's latency, however many changes were sent, shows there is no queue build-up
  (Panel coalesces pending slider events, only the latest value is processed).

Run: ``python benchmarks/bench_app_browser.py [--steps 40] [--drag-seconds 3] [--loads 5]``.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))

from machine import summary_line  # noqa: E402
from playwright.sync_api import sync_playwright  # noqa: E402
from support.serving import serve  # noqa: E402

CHROMIUM = "/usr/bin/chromium"
ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
        "--disable-component-update", "--no-first-run"]

INSTRUMENT = """(sliderId) => {
  const doc = Bokeh.documents[0];
  const source = doc.get_model_by_name('setpoint-pid');
  const slider = doc.get_model_by_id(sliderId);
  window.__imc = {t0: 0, renders: [], slider: slider};
  source.properties.data.change.connect(() => {
    // BokehJS requested its repaint while applying the change; this frame callback runs after it.
    requestAnimationFrame(() => window.__imc.renders.push(performance.now()));
  });
  return [slider.start, slider.end, slider.value];
}"""

STEP = """async (value) => {
  const imc = window.__imc;
  const n = imc.renders.length;
  const t0 = performance.now();
  imc.slider.value = value;
  const deadline = t0 + 10000;
  while (imc.renders.length === n && performance.now() < deadline) {
    await new Promise(r => setTimeout(r, 1));
  }
  return imc.renders.length > n ? imc.renders[n] - t0 : null;
}"""

DRAG = """async ([values, interval]) => {
  const imc = window.__imc;
  const n = imc.renders.length;
  const start = performance.now();
  for (const v of values) {
    imc.slider.value = v;
    await new Promise(r => setTimeout(r, interval));
  }
  const last = performance.now();
  return [start, last, n];
}"""


#: Resolves, in the page, with the time (ms after navigation start) of the first frame painted after the
#: setpoint plot's ColumnDataSource holds the PID response (the plot then shows it).
FIRST_PLOT = """() => new Promise((resolve) => {
  const ready = () => {
    if (!(window.Bokeh && Bokeh.documents.length > 0)) return false;
    const source = Bokeh.documents[0].get_model_by_name('setpoint-pid');
    if (!source) return false;
    const data = source.data instanceof Map ? Object.fromEntries(source.data) : source.data;
    return data.y !== undefined && data.y.length > 0;
  };
  const poll = () => {
    if (ready()) requestAnimationFrame(() => requestAnimationFrame(() => resolve(performance.now())));
    else setTimeout(poll, 5);
  };
  poll();
})"""


#: Records (ms after navigation start) when BokehJS has built the session's document in the page.
WATCH_DOCUMENT = """(() => {
  const poll = () => {
    if (window.Bokeh && Bokeh.documents && Bokeh.documents.length > 0) window.__imc_doc = performance.now();
    else setTimeout(poll, 2);
  };
  poll();
})()"""

#: Where a page load's time goes: server response (the session's document is built before it), scripts
#: and styles loaded (DOMContentLoaded), document received and built by BokehJS, first painted plot.
PHASES = """() => {
  const n = performance.getEntriesByType('navigation')[0];
  const bytes = performance.getEntriesByType('resource').reduce((a, r) => a + (r.transferSize || 0), 0);
  return {response: n.responseStart, scripts: n.domContentLoadedEventEnd, document: window.__imc_doc ?? NaN,
          resource_kb: bytes / 1024};
}"""


def first_plot_times(url: str, loads: int, phases: list[dict[str, float]] | None = None) -> list[float]:
    """Milliseconds from the page request to the first painted setpoint plot, one fresh context per load.

    ``phases``, if given, receives each load's :data:`PHASES` (and ``first_plot``).
    """
    times = []
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        for _ in range(loads):
            context = browser.new_context(viewport={"width": 1280, "height": 720})
            page = context.new_page()
            page.add_init_script(WATCH_DOCUMENT)
            page.goto(url, wait_until="commit")
            times.append(float(page.evaluate(FIRST_PLOT)))
            measured = page.evaluate(PHASES)
            # the rest of the page (held back from the first document) is in: no placeholder is left
            page.wait_for_selector(".imc-drawing", state="detached", timeout=60_000)
            complete = float(page.evaluate("() => performance.now()"))
            if phases is not None:
                phases.append({**measured, "first_plot": times[-1], "complete": complete})
            context.close()
        browser.close()
    return times


def _pct(values: list[float], q: float) -> float:
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, int(round(q * (len(ordered) - 1))))]


def run(steps: int = 40, drag_seconds: float = 3.0, loads: int = 5) -> dict[str, float]:
    """Serve the app, drive Chromium, return the latency figures in milliseconds."""
    served = serve()
    try:
        served.get()  # the first request imports and warms the app; it is not a user's page load
        phases: list[dict[str, float]] = []
        loads_ms = first_plot_times(served.url, loads, phases)
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=CHROMIUM, args=ARGS)
            page = browser.new_page(viewport={"width": 1280, "height": 720})
            page.goto(served.url)
            page.wait_for_selector(".imc-view-setpoint canvas", timeout=60_000)
            dash = served.latest()
            page.wait_for_function("() => window.Bokeh && Bokeh.documents.length > 0", timeout=60_000)
            page.wait_for_selector(".imc-drawing", state="detached", timeout=60_000)  # the whole page is in
            time.sleep(1.0)
            slider = dash.controls["lam"].widget._slider
            slider_id = next(iter(slider._models.values()))[0].id
            start, end, _ = page.evaluate(INSTRUMENT, slider_id)
            span = end - start
            values = [start + span * (0.15 + 0.5 * ((i * 7) % steps) / steps) for i in range(steps)]
            for v in values[:5]:  # warm-up
                page.evaluate(STEP, round(v, 4))
            latencies = []
            for v in values:
                ms = page.evaluate(STEP, round(v, 4))
                if ms is None:
                    raise RuntimeError("the plot did not update within 10 s")
                latencies.append(ms)
            count = int(drag_seconds * 1000 / 16)
            drag_values = [round(start + span * (0.1 + 0.6 * i / count), 4) for i in range(count)]
            updates_before = dash.updates
            t_start, t_last, n_before = page.evaluate(DRAG, [drag_values, 16])
            final = drag_values[-1]
            deadline = time.monotonic() + 20
            while not (dash.snapshot.tuning.lam == final and page.evaluate(
                    "([n]) => window.__imc.renders.length > n", [n_before])):
                if time.monotonic() > deadline:
                    raise RuntimeError("the drag's last value never reached the plot")
                time.sleep(0.01)
            # Wait for the render of the final value: the last render after the server applied it.
            time.sleep(0.5)
            renders = page.evaluate("() => window.__imc.renders")[n_before:]
            in_drag = [t for t in renders if t <= t_last]
            settle = renders[-1] - t_last if renders else float("nan")
            server_updates = dash.updates - updates_before
            browser.close()
    finally:
        served.stop()
    gaps = [b - a for a, b in zip(in_drag, in_drag[1:], strict=False)]
    return {
        "first_plot_median_ms": statistics.median(loads_ms), "first_plot_max_ms": max(loads_ms),
        "step_median_ms": statistics.median(latencies), "step_p95_ms": _pct(latencies, 0.95),
        "step_max_ms": max(latencies), "drag_events": count, "drag_server_updates": server_updates,
        "drag_renders_during": len(in_drag), "drag_mean_gap_ms": statistics.mean(gaps) if gaps else float("nan"),
        "drag_settle_ms": settle, "drag_duration_ms": t_last - t_start,
        **{f"load_{key}_median": statistics.median(p[key] for p in phases) for key in phases[0]},
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=40)
    parser.add_argument("--drag-seconds", type=float, default=3.0)
    parser.add_argument("--loads", type=int, default=5)
    args = parser.parse_args()
    r = run(args.steps, args.drag_seconds, args.loads)
    print(summary_line())
    print(f"page request -> first painted plot (Chromium, fresh context): median {r['first_plot_median_ms']:.0f} ms, "
          f"max {r['first_plot_max_ms']:.0f} ms  (target < 3000 ms: "
          f"{'met' if r['first_plot_median_ms'] < 3000 else 'NOT met'})")
    print(f"  where it goes (medians, ms after the request): server response {r['load_response_median']:.0f} "
          f"(the session's document is built first), scripts and styles loaded {r['load_scripts_median']:.0f} "
          f"({r['load_resource_kb_median']:.0f} kB), document built by BokehJS {r['load_document_median']:.0f}, "
          f"first painted plot {r['load_first_plot_median']:.0f}; the rest of the page (held back from the first "
          f"document) in {r['load_complete_median']:.0f}")
    print(f"λ change -> re-rendered plot (Chromium): median {r['step_median_ms']:.0f} ms, "
          f"p95 {r['step_p95_ms']:.0f} ms, max {r['step_max_ms']:.0f} ms  (target p95 <= 100 ms: "
          f"{'met' if r['step_p95_ms'] <= 100 else 'NOT met'})")
    print(f"drag: {r['drag_events']} changes in {r['drag_duration_ms']:.0f} ms -> {r['drag_server_updates']} server "
          f"updates, {r['drag_renders_during']} re-renders during the drag (every {r['drag_mean_gap_ms']:.0f} ms); "
          f"last value on screen {r['drag_settle_ms']:.0f} ms after the last change")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
