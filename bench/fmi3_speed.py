"""The `smsi` scenario (5 s at a 1 ms base step, no logging) on the native set as FMI 2.0 and as FMI 3.0,
side by side: the orchestrator's loop time per run, each set once per round, the order alternated,
medians and the per-round ratio FMI 3 / FMI 2 (this machine is shared and noisy). Both runs are first
checked to give the same last values bit for bit.
Usage: python bench/fmi3_speed.py [--rounds N]
"""
from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
from smsi.orchestrate.fmu_store import ensure_fmus  # noqa: E402
from smsi.orchestrate.native import with_native  # noqa: E402
from smsi.orchestrate.run import run  # noqa: E402


def once(replace, log=False):
    with tempfile.TemporaryDirectory(prefix="smsi_bench_") as out:
        return run("smsi", Path(out), replace=replace, log=log, plots=False, progress=False)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=5)
    args = parser.parse_args(argv)
    ensure_fmus()
    ensure_fmus(fmi=3)
    sets = {fmi: with_native("smsi", fmi=fmi) for fmi in (2, 3)}
    logged = {fmi: once(r, log=True) for fmi, r in sets.items()}
    if any(not (logged[2].data[k] == logged[3].data[k]).all() for k in logged[2].data):
        raise SystemExit("the FMI 2 and FMI 3 runs differ: nothing to compare")
    times = {2: [], 3: []}
    for k in range(args.rounds):
        for fmi in ((2, 3) if k % 2 == 0 else (3, 2)):
            times[fmi].append(once(sets[fmi]).summary["loop_time_s"])
    print(f"smsi scenario, native set, 5000 steps, no logging; loop time, median of {args.rounds} rounds")
    for fmi in (2, 3):
        print(f"FMI {fmi}.0  {statistics.median(times[fmi]):.3f} s  ({statistics.median(times[fmi]) / 5000 * 1e6:.1f} us/step)")
    ratio = statistics.median(b / a for a, b in zip(times[2], times[3]))
    print(f"FMI 3 / FMI 2 per round: median {ratio:.3f}x")
    return 0


if __name__ == "__main__":
    sys.exit(main())
