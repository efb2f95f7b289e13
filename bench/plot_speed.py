"""What the run's plots (panels.png) cost, before and after, each in a fresh interpreter (import included).

  before  pyplot, constrained_layout, the panels drawn from results.csv read back (as run.py did)
  after   plots.plot_run: a Figure on an Agg canvas, fixed margins, drawn from the run's arrays in memory
Each variant runs in its own subprocess per round (interleaved); printed: the matplotlib import, reading
results.csv (before only), drawing, savefig, and the total, medians over the rounds.
Usage: python bench/plot_speed.py [--rounds N]
"""
from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

COMMON = """
import json, sys, time
t0 = time.perf_counter()
"""

BEFORE = COMMON + """
import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt
t1 = time.perf_counter()
from smsi.orchestrate import plots
data = plots.read_results(sys.argv[1])
summary = plots._summary(sys.argv[1])
t2 = time.perf_counter()
fig, axes = plt.subplots(2, 2, figsize=(10, 7), constrained_layout=True)
plots._draw(axes, plots.panel_series(data, summary), None, with_command=True, units=summary.get("units"))
fig.suptitle(summary.get("scenario", ""))
t3 = time.perf_counter()
fig.savefig(sys.argv[1] + "/before.png", dpi=110)
plt.close(fig)
t4 = time.perf_counter()
print(json.dumps({"import": t1 - t0, "read": t2 - t1, "draw": t3 - t2, "save": t4 - t3, "total": t4 - t0}))
"""

AFTER = """
import json, sys, time
from smsi.orchestrate import plots
data = plots.read_results(sys.argv[1])            # in a run these arrays are already in memory
summary = plots._summary(sys.argv[1])
t0 = time.perf_counter()
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
t1 = time.perf_counter()
fig, axes = plots._figure()
plots._draw(axes, plots.panel_series(data, summary), None, with_command=True, units=summary.get("units"))
fig.suptitle(summary.get("scenario", ""))
t3 = time.perf_counter()
fig.savefig(sys.argv[1] + "/after.png", dpi=110)
t4 = time.perf_counter()
print(json.dumps({"import": t1 - t0, "read": 0.0, "draw": t3 - t1, "save": t4 - t3, "total": t4 - t0}))
"""


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=5)
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="smsi_plotbench_") as tmp:
        subprocess.run([sys.executable, "-m", "smsi.orchestrate.cli", "run", "smsi", "--native", "--no-plots",
                        "--out", tmp], check=True, capture_output=True)
        times = {"before": [], "after": []}
        for _ in range(args.rounds):
            for name, code in (("before", BEFORE), ("after", AFTER)):
                out = subprocess.run([sys.executable, "-c", code, tmp], check=True, capture_output=True, text=True)
                times[name].append(json.loads(out.stdout.splitlines()[-1]))
    print(f"panels.png of the smsi scenario (5001 points), fresh interpreter each, median of {args.rounds} rounds (s)")
    print(f"{'':<8}{'import':>9}{'read csv':>10}{'draw':>8}{'savefig':>9}{'total':>8}{'vs before':>11}")
    for name in ("before", "after"):
        med = {k: statistics.median(t[k] for t in times[name]) for k in ("import", "read", "draw", "save", "total")}
        ratio = statistics.median(b["total"] / t["total"] for b, t in zip(times["before"], times[name]))
        print(f"{name:<8}{med['import']:9.3f}{med['read']:10.3f}{med['draw']:8.3f}{med['save']:9.3f}"
              f"{med['total']:8.3f}{ratio:10.2f}x")
    return 0


if __name__ == "__main__":
    sys.exit(main())
