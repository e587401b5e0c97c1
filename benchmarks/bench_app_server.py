"""Server-side latency of the dashboard: one λ change to an updated Bokeh document.

Builds one dashboard on a Bokeh :class:`~bokeh.document.Document` (as a server session does), then
sets the λ parameter to a sequence of values; each timing runs from the assignment until the
response ColumnDataSources hold the new data (the update is synchronous: imccore tuning and
analysis, every CDS, the tuning card's panes, inside one ``hold``). The bare
``imccore.tune`` + ``imccore.analyze`` time for the same values is measured in the same run.

Run: ``python benchmarks/bench_app_server.py [--repeats 60]``. Target: median <= 30 ms.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import numpy as np  # noqa: E402
from bokeh.document import Document  # noqa: E402
from machine import summary_line  # noqa: E402
from panel.io.state import set_curdoc  # noqa: E402

import imccore as ic  # noqa: E402
from app import engine  # noqa: E402
from app.dashboard import Dashboard  # noqa: E402


def _stats(samples: list[float]) -> tuple[float, float]:
    ms = sorted(1e3 * s for s in samples)
    return statistics.median(ms), ms[min(len(ms) - 1, int(round(0.95 * (len(ms) - 1))))]


def bench(repeats: int = 60) -> dict[str, float]:
    """Time ``repeats`` λ changes through the dashboard and through imccore alone."""
    doc = Document()
    with set_curdoc(doc):
        dash = Dashboard(sync_url=False, defer=False)
        dash.layout.server_doc(doc)
        widget = dash.controls["lam"].widget
        lams = np.linspace(widget.start + 0.2 * (widget.end - widget.start), widget.start + 0.6 * (widget.end -
                           widget.start), repeats)
        source = dash.plots.setpoint.pid
        app_times, core_times = [], []
        for lam in lams:
            before = source.data["y"]
            t0 = time.perf_counter()
            dash.state.lam = float(lam)
            app_times.append(time.perf_counter() - t0)
            if source.data["y"] is before or dash.snapshot.tuning.lam != float(lam):
                raise RuntimeError("the setpoint CDS was not updated")
        model = dash.snapshot.model
        for lam in lams:
            t0 = time.perf_counter()
            tuning = ic.tune(model, rule=dash.state.rule, lam=float(lam), order=dash.state.order)
            ic.analyze(tuning, gd_tau=dash.state.gd_tau, n_points=engine.N_POINTS, imc_order=dash.state.order)
            core_times.append(time.perf_counter() - t0)
    app_med, app_p95 = _stats(app_times)
    core_med, core_p95 = _stats(core_times)
    return {"app_median_ms": app_med, "app_p95_ms": app_p95, "core_median_ms": core_med, "core_p95_ms": core_p95,
            "ratio_median": app_med / core_med}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=60)
    args = parser.parse_args()
    bench(5)  # warm-up (imports, first renders)
    r = bench(args.repeats)
    print(summary_line())
    print(f"dashboard λ change -> updated document: median {r['app_median_ms']:.1f} ms, p95 {r['app_p95_ms']:.1f} ms")
    print(f"bare imccore tune+analyze (n_points={engine.N_POINTS}): median {r['core_median_ms']:.1f} ms, "
          f"p95 {r['core_p95_ms']:.1f} ms")
    print(f"ratio dashboard / imccore (median): {r['ratio_median']:.2f}")
    print(f"target median <= 30 ms: {'met' if r['app_median_ms'] <= 30 else 'NOT met'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
