"""Monte Carlo samples per second on the native set, in one process: the Python tick loop against the
compiled one (compiled_loop.py), side by side.

The study is bench/montecarlo_scaling.py's (`smsi` scenario, plant.youngs_modulus +-10 %, plant.tip_mass
0.02..0.08, full stop time) on the native set (smsi run --native's FMUs), run serially on one instance
set as a study worker runs its batches (studies/runner.SampleRunner on the FMU thread: fmi2Reset,
initialisation, the loop, the metrics from the MemorySink). Each round runs the same samples with
loop=python, then loop=c; medians over the rounds of samples per second of wall time and of the FMU
thread's CPU time (less noisy on a shared machine), and their ratio per round. The metrics of both loops
must be identical, sample for sample (bit for bit).
Usage: python bench/montecarlo_native.py [--samples N] [--rounds R]
"""
from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
from smsi.orchestrate.fmu_store import load_system  # noqa: E402
from smsi.orchestrate.native import with_native  # noqa: E402
from smsi.orchestrate.studies.montecarlo import prepare_montecarlo  # noqa: E402
from smsi.orchestrate.studies.runner import FMU_THREAD, SampleRunner  # noqa: E402

VARY = ["plant.youngs_modulus=+-10%", "plant.tip_mass=0.02:0.08"]


def measure(study, loop: str, samples: int):
    task = study.task()
    variant = next(iter(task.variants.values()))
    values = [v for _, v in study.sample_values(range(samples))]

    def go():
        runner = SampleRunner(task, study.fmu_bytes)
        runner.simulation.loop = loop
        try:
            runner.run(variant, values[0])                  # warm: the first run chooses the loop
            assert runner.simulation.loop_ran == loop
            t0, c0 = time.perf_counter(), time.thread_time()
            records = [runner.run(variant, v) for v in values]
            wall, cpu = time.perf_counter() - t0, time.thread_time() - c0
        finally:
            runner.close()
        return samples / wall, samples / cpu, records
    return FMU_THREAD.call(go)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=40)
    parser.add_argument("--rounds", type=int, default=3)
    args = parser.parse_args(argv)
    study = prepare_montecarlo(load_system("smsi"), samples=args.samples, vary=VARY, seed=1,
                               replace=with_native("smsi"))
    rows = {"python": [], "c": []}
    for _ in range(args.rounds):
        records = {}
        for loop in ("python", "c"):
            wall, cpu, records[loop] = measure(study, loop, args.samples)
            rows[loop].append((wall, cpu))
        assert records["python"] == records["c"], "the loops' metrics differ"
    print(f"Monte Carlo on the native set, smsi scenario {study.system.stop_time:g} s per sample, {args.samples} "
          f"samples, serial, median of {args.rounds} rounds; metrics identical in both loops")
    print(f"{'loop':<10}{'samples/s (wall)':>18}{'samples/s (CPU)':>17}{'vs python (CPU)':>17}")
    for loop in ("python", "c"):
        wall = statistics.median(r[0] for r in rows[loop])
        cpu = statistics.median(r[1] for r in rows[loop])
        ratio = statistics.median(c[1] / p[1] for c, p in zip(rows[loop], rows["python"]))
        print(f"{loop:<10}{wall:18.1f}{cpu:17.1f}{ratio:16.1f}x")
    return 0


if __name__ == "__main__":
    sys.exit(main())
