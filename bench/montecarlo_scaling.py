"""Monte Carlo samples per second with 1 and 2 dask workers on this machine, and where the time goes.

Each round starts a LocalCluster of 1, then of 2 single-threaded worker processes (interleaved, in one
run, so the ratio is taken side by side on this shared machine) and runs the same study on it: the
`smsi` scenario, plant.youngs_modulus +-10 % and plant.tip_mass 0.02..0.08, full stop time. Reported:
samples per second (study wall time, cluster start-up excluded and shown apart), the 2-worker / 1-worker
ratio per round (median), and the workers' own accounting: setup (writing the FMU files, reading them,
planning, instantiating: once per process), runs (fmi2Reset, initialisation, the loop, metrics), and the
rest of workers x wall time (scheduling, transport, the tail where one worker waits for the other).
CPU s/run is the workers' CPU time per run and CPU/wall the cores our workers kept busy: when other
processes load the machine, wall time per run grows while CPU time per run does not, and the
2-worker gain is bounded by the cores actually free (printed from /proc/loadavg before each study).
An in-process serial run (no dask) is the baseline, and a last section measures the CPU time the
metrics cost a run (MemorySink + compute_metrics against no sink) on one instance set.

Usage: python bench/montecarlo_scaling.py [--samples N] [--rounds R] [--stop-time S] [--c-plant] [--sinks-only]
"""
from __future__ import annotations

import argparse
import pickle
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
from smsi.orchestrate.fmu_store import ensure_fmus, fmu_dir, load_system  # noqa: E402
from smsi.orchestrate.studies.dask_driver import dask_client  # noqa: E402
from smsi.orchestrate.studies.montecarlo import prepare_montecarlo, run_montecarlo  # noqa: E402

VARY = ["plant.youngs_modulus=+-10%", "plant.tip_mass=0.02:0.08"]


def account(result) -> dict:
    b = result.batches
    setup = sum(x["setup_s"] for x in b)
    runs = sum(x["run_s"] for x in b)
    loop = sum(x["loop_s"] for x in b)
    n = result.workers or 1
    cpu = sum(x["cpu_s"] for x in b)
    return {"wall": result.wall_time_s, "setup": setup, "runs": runs, "loop": loop,
            "other": n * result.wall_time_s - setup - runs, "setups": sum(x["setups"] for x in b),
            "per_run": runs / max(1, sum(x["runs"] for x in b)), "cpu_per_run": cpu / max(1, sum(x["runs"] for x in b)),
            "busy_cores": cpu / result.wall_time_s}


def load() -> str:
    try:
        return Path("/proc/loadavg").read_text().split()[0]
    except OSError:
        return "?"


def on_cluster(study, workers: int) -> tuple[float, dict]:
    print(f"  load average {load()} before the {workers}-worker study", file=sys.stderr)
    t0 = time.perf_counter()
    with dask_client(workers=workers) as client:
        client.wait_for_workers(workers)
        start = time.perf_counter() - t0
        result = run_montecarlo(study, client, progress=False)
    assert not result.failures, result.failures[0]
    return start, account(result) | {"records": result.records}


def sink_costs(study, repeats: int = 9) -> dict[str, float]:
    """Least CPU time (of the FMU thread: robust to other processes' load) of one run with no sink
    and with the MemorySink studies use, runs interleaved."""
    from smsi.orchestrate.studies.runner import FMU_THREAD, SampleRunner

    task = study.task()
    values = study.sample_values([0])[0][1]

    def measure():
        runner = SampleRunner(task, study.fmu_bytes)
        params = runner.parameters(next(iter(task.variants.values())), values)
        best = {"no sink": [], "MemorySink + metrics": []}
        try:
            for _ in range(repeats):
                t0 = time.thread_time()
                runner.simulation.run(params)
                best["no sink"].append(time.thread_time() - t0)
                t0 = time.thread_time()
                runner.run(next(iter(task.variants.values())), values)
                best["MemorySink + metrics"].append(time.thread_time() - t0)
        finally:
            runner.close()
        return {k: min(v) for k, v in best.items()}

    return FMU_THREAD.call(measure)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=24)
    parser.add_argument("--rounds", type=int, default=2)
    parser.add_argument("--stop-time", type=float, default=None)
    parser.add_argument("--c-plant", action="store_true", help="run the C plant instead of the Python one")
    parser.add_argument("--sinks-only", action="store_true", help="only the sink costs")
    args = parser.parse_args(argv)
    ensure_fmus()
    replace = {"plant": fmu_dir() / "plant_c.fmu"} if args.c_plant else None
    study = prepare_montecarlo(load_system("smsi"), samples=args.samples, vary=VARY, seed=1, replace=replace,
                               stop_time=args.stop_time)
    stop = study.system.stop_time
    task_bytes = len(pickle.dumps(study.task()))
    fmu_bytes = sum(len(b) for b in study.fmu_bytes.values())

    if args.sinks_only:
        print_sink_costs(study)
        return 0
    serial = run_montecarlo(study, None, progress=False)
    base = account(serial)
    rows: dict[int, list] = {1: [], 2: []}
    for _ in range(args.rounds):
        for n in (1, 2):
            start, acc = on_cluster(study, n)
            assert acc.pop("records") == serial.records, "a dask run differs from the serial one"
            rows[n].append((start, acc))
    ratios = [a2["wall"] and (a1["wall"] / a2["wall"]) for (_, a1), (_, a2) in zip(rows[1], rows[2])]

    plant = "C plant" if args.c_plant else "Python plant"
    print(f"smsi scenario, {plant}, {stop:g} s per run, {args.samples} samples, {args.rounds} rounds (medians); "
          f"results identical to the serial run in every round")
    print(f"transport: FMU files {fmu_bytes / 1e6:.2f} MB once per worker, task spec {task_bytes / 1e3:.1f} kB "
          f"per batch, results a few hundred bytes per run")
    print(f"{'configuration':<22}{'start (s)':>10}{'study (s)':>10}{'samples/s':>10}"
          f"{'setup (s)':>10}{'runs (s)':>10}{'loop (s)':>10}{'other (s)':>10}{'s/run':>8}{'CPU s/run':>10}"
          f"{'CPU/wall':>9}")
    print(f"{'serial, no dask':<22}{'-':>10}{base['wall']:10.2f}{args.samples / base['wall']:10.2f}"
          f"{base['setup']:10.2f}{base['runs']:10.2f}{base['loop']:10.2f}{'-':>10}{base['per_run']:8.3f}"
          f"{base['cpu_per_run']:10.3f}{base['busy_cores']:9.2f}")
    for n in (1, 2):
        med = {k: statistics.median(a[k] for _, a in rows[n]) for k in rows[n][0][1]}
        start = statistics.median(s for s, _ in rows[n])
        print(f"{f'dask, {n} worker' + ('s' if n > 1 else ''):<22}{start:10.2f}{med['wall']:10.2f}"
              f"{args.samples / med['wall']:10.2f}{med['setup']:10.2f}{med['runs']:10.2f}{med['loop']:10.2f}"
              f"{med['other']:10.2f}{med['per_run']:8.3f}{med['cpu_per_run']:10.3f}{med['busy_cores']:9.2f}")
    print(f"scaling, 2 workers / 1 worker: {statistics.median(ratios):.2f}x "
          f"(per round: {', '.join(f'{r:.2f}' for r in ratios)})")
    print_sink_costs(study)
    return 0


def print_sink_costs(study) -> None:
    costs = sink_costs(study)
    extra = costs["MemorySink + metrics"] / costs["no sink"] - 1
    print("CPU time of one run on one instance set, least of 9 interleaved: "
          + ", ".join(f"{k} {v:.3f} s" for k, v in costs.items()) + f" ({extra:+.1%} for the metrics)")


if __name__ == "__main__":
    sys.exit(main())
