"""What fmpy's co-simulation loop does for an FMI 3.0 FMU with a periodic time-based clock: the measurement
behind docs/fmi3.md's decision to keep the controller fixed-step in FMI 3.0.

fmpy's simulate_fmu (simulation.simulateCS, use_event_mode=True) drives the real FMI 3.0 controller_c
through a recording wrapper, its model description given a time-based input clock of the controller's
period (5 ms, intervalVariability="constant") as a clocked controller would declare it. The event-mode
calls (which our FMU, declared without event mode, refuses) are answered by the wrapper as an FMU with
no further discrete-state iteration would answer; every call is counted. A host that drives the clock
must call fmi3SetClock (activating it at each tick, in event mode) and would read the interval with
fmi3GetIntervalDecimal; the printed counts say whether fmpy does.
Usage: python bench/fmi3_clock_probe.py [--stop-time S]
"""
from __future__ import annotations

import argparse
import collections
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

EVENT_CALLS = {"enterEventMode": None, "enterStepMode": None,
               "updateDiscreteStates": (False, False, False, False, False, 0.0)}
CLOCK_CALLS = ("setClock", "getClock", "getIntervalDecimal", "getIntervalFraction", "getShiftDecimal",
               "fmi3SetClock", "fmi3GetClock", "fmi3GetIntervalDecimal", "fmi3GetIntervalFraction")


class Recording:
    """The FMU3Slave, every attribute access counted; event-mode and clock calls answered here."""

    def __init__(self, fmu):
        self._fmu = fmu
        self.calls = collections.Counter()

    def __getattr__(self, name):
        self.calls[name] += 1
        if name in EVENT_CALLS:
            return lambda *a, **k: EVENT_CALLS[name]
        if name in CLOCK_CALLS:
            return lambda *a, **k: None
        return getattr(self._fmu, name)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--stop-time", type=float, default=0.1)
    args = parser.parse_args(argv)
    import fmpy
    from fmpy.fmi3 import FMU3Slave
    from fmpy.model_description import ModelVariable
    from fmpy.simulation import simulateCS
    from smsi.fmus.c_fmu import build_native

    with tempfile.TemporaryDirectory(prefix="smsi_clock_probe_") as tmp:
        path = build_native("controller_c", Path(tmp), fmi=3)
        md = fmpy.read_model_description(str(path))
        clock = ModelVariable(name="sample", valueReference=1001, type="Clock", causality="input",
                              variability="discrete")
        clock.intervalVariability, clock.intervalDecimal = "constant", 0.005
        md.modelVariables.append(clock)
        unzipped = fmpy.extract(str(path))
        fmu = FMU3Slave(guid=md.instantiationToken, unzipDirectory=unzipped, modelIdentifier="controller_c",
                        instanceName="probe")
        fmu.instantiate()
        probe = Recording(fmu)
        result = simulateCS(md, probe, 0.0, args.stop_time, None, {"mode": 2}, False, None, ["torque"], 0.001,
                            None, None, False, True, False, False, True, True, False)
        fmu.freeInstance()
    ticks = round(args.stop_time / 0.005)
    print(f"fmpy {fmpy.__version__} simulateCS(use_event_mode=True), {args.stop_time:g} s at a 1 ms step, "
          f"a 5 ms time-based clock ({ticks} ticks due):")
    for name in ("doStep", "enterEventMode", "updateDiscreteStates", "enterStepMode") + CLOCK_CALLS[:5]:
        print(f"  {name:<22}{probe.calls[name]:>6}")
    print(f"  {len(result)} result rows; the clock was activated {probe.calls['setClock'] + probe.calls['fmi3SetClock']} "
          f"times of the {ticks} due")
    return 0


if __name__ == "__main__":
    sys.exit(main())
