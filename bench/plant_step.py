"""Cost of one doStep of each plant FMU (Python via pythonfmu, C) from fmpy, measured side by side.

Calls the raw fmi2DoStep/fmi2SetReal/fmi2GetReal function pointers on preallocated ctypes arrays, as the
orchestrator's hot path does, so the figure is the FMU's own cost plus one ctypes call each. The two
FMUs are timed in alternating rounds in one process, and the ratio is taken per round (this machine is
shared and noisy: ratios are stable where absolute times drift). Usage: python bench/plant_step.py
"""
from __future__ import annotations

import argparse
import ctypes
import statistics
import sys
import time
from pathlib import Path

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
from smsi.orchestrate.fmu_store import ensure_fmus  # noqa: E402

OUTPUTS = ("hub_angle", "hub_rate", "tip_deflection", "tip_arc")


class RawPlant:
    def __init__(self, path: Path):
        md = read_model_description(str(path))
        self.fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(path)),
                             modelIdentifier=md.coSimulation.modelIdentifier, instanceName=path.stem)
        vr = {v.name: v.valueReference for v in md.modelVariables}
        self.fmu.instantiate()
        self.fmu.setupExperiment(startTime=0.0)
        self.fmu.enterInitializationMode()
        self.fmu.exitInitializationMode()
        self.in_vr = (ctypes.c_uint * 1)(vr["torque"])
        self.in_buf = (ctypes.c_double * 1)(1.0)
        self.out_vr = (ctypes.c_uint * len(OUTPUTS))(*[vr[n] for n in OUTPUTS])
        self.out_buf = (ctypes.c_double * len(OUTPUTS))()
        self.t = 0.0

    def steps(self, n: int, h: float = 0.001) -> float:
        f, c = self.fmu, self.fmu.component
        do_step, set_real, get_real = f.fmi2DoStep, f.fmi2SetReal, f.fmi2GetReal
        in_vr, in_buf, out_vr, out_buf, n_out = self.in_vr, self.in_buf, self.out_vr, self.out_buf, len(OUTPUTS)
        t = self.t
        start = time.perf_counter()
        for _ in range(n):
            set_real(c, in_vr, 1, in_buf)
            do_step(c, t, h, 1)
            get_real(c, out_vr, n_out, out_buf)
            t += h
        elapsed = time.perf_counter() - start
        self.t = t
        return elapsed / n

    def close(self):
        self.fmu.terminate()
        self.fmu.freeInstance()


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=2000, help="steps per round")
    parser.add_argument("--rounds", type=int, default=7)
    args = parser.parse_args(argv)
    fmu_dir = ensure_fmus()
    py, c = RawPlant(fmu_dir / "plant.fmu"), RawPlant(fmu_dir / "plant_c.fmu")
    py.steps(200), c.steps(200)  # warm up: caches, matrix exponential, imports
    rows = []
    for _ in range(args.rounds):
        tp, tc = py.steps(args.steps), c.steps(args.steps)
        rows.append((tp, tc, tp / tc))
    py.close(), c.close()
    tp = statistics.median(r[0] for r in rows)
    tc = statistics.median(r[1] for r in rows)
    ratio = statistics.median(r[2] for r in rows)
    print(f"one plant doStep (+ setReal torque, getReal 4 outputs), median of {args.rounds} rounds x {args.steps} steps")
    print(f"{'plant (pythonfmu)':<22}{tp * 1e6:10.2f} us")
    print(f"{'plant_c (C)':<22}{tc * 1e6:10.2f} us")
    print(f"{'ratio python / C':<22}{ratio:10.1f} x   (per-round ratios {min(r[2] for r in rows):.1f} .. {max(r[2] for r in rows):.1f})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
