"""Orchestrator cost per macro step against a hand-written loop making the same FMI calls.

System: the `smsi` scenario with the C plant swapped in (so FMU work is small and the master's own
overhead shows), or with `--native` the whole native set (plant_c, controller_c, shaper_c, command_c);
no logging. The hand loop sets the same parameters, then per 1 ms tick makes exactly
the calls the Gauss-Seidel schedule needs, on preallocated ctypes arrays with the raw fmi2 function
pointers: read every declared output of the due components, set the connected inputs in dependency
order (command -> shaper -> controller -> plant), doStep the due ones (the controller every 5 ticks).
The hand loop calls the functions as the orchestrator does, directly (`direct=True`, the default
here: FmuInstance.direct, no argtypes, ctypes arguments of the exact C types), or through fmpy's
argtypes as the orchestrator did before (bench/argtypes_calls.py), so a ratio is always the master's
own bookkeeping.
Rounds alternate master / hand loop in one process and the ratio is taken per round, because this
machine is shared and absolute times drift. Usage: python bench/master_overhead.py [--rounds N] [--native]
(bench/native_speed.py reuses HandLoop for issue 8's figures.)
"""
from __future__ import annotations

import argparse
import ctypes
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
from smsi.orchestrate.fmu_instance import FmuInstance  # noqa: E402
from smsi.orchestrate.fmu_store import ensure_fmus, fmu_dir, load_system  # noqa: E402
from smsi.orchestrate.configure import configure  # noqa: E402
from smsi.orchestrate.master import run_master  # noqa: E402
from smsi.orchestrate.native import with_native  # noqa: E402


def configured_system(stop_time, native: bool = False):
    """The `smsi` scenario with plant_c (or, native, every component on its C twin), configured."""
    ensure_fmus()
    replace = with_native("smsi", fmu_dir=fmu_dir()) if native else {"plant": fmu_dir() / "plant_c.fmu"}
    system, _ = configure(load_system("smsi"), replace=replace, stop_time=stop_time)
    return system


class Raw:
    """One FMU set up through FmuInstance, then driven by raw calls on preallocated arrays."""

    def __init__(self, component, start, component_step, direct=False):
        self.inst = FmuInstance(component.name, component.source)
        self.inst.instantiate(logging_on=False)
        self.inst.setup_experiment(start)
        self.inst.enter_initialization_mode()
        for name, value in component.parameters.items():
            self.inst.set_value(name, value)
        self.inst.exit_initialization_mode()
        outs = [c.name for c in component.connectors if c.kind == "output"]
        ins = [c.name for c in component.connectors if c.kind == "input"]
        var = self.inst.variables
        self.out_index = {n: i for i, n in enumerate(outs)}
        self.in_index = {n: i for i, n in enumerate(ins)}
        self.out_vr = (ctypes.c_uint * len(outs))(*[var[n].valueReference for n in outs])
        self.out_buf = (ctypes.c_double * len(outs))()
        self.n_out = ctypes.c_size_t(len(outs)) if direct else len(outs)
        self.in_vr = (ctypes.c_uint * max(len(ins), 1))(*[var[n].valueReference for n in ins])
        self.in_buf = (ctypes.c_double * max(len(ins), 1))()
        self.n_in = ctypes.c_size_t(len(ins)) if direct else len(ins)
        self.c = self.inst.component
        call = self.inst.direct if direct else self.inst.raw
        self.get = call("fmi2GetReal")
        self.set = call("fmi2SetReal")
        self.step = call("fmi2DoStep")
        self.h = ctypes.c_double(component_step) if direct else component_step


class HandLoop:
    """The hand-written loop's instances, set up and initialised; `run()` runs every tick once."""

    def __init__(self, system, direct: bool = True):
        self.direct = direct
        self.start, self.base = system.start_time, system.step
        self.n_steps = int(round((system.stop_time - self.start) / self.base))
        self.every = self._ticks(system.components["controller"])
        self.fmus = {name: Raw(c, self.start, self.base * self._ticks(c), direct)
                     for name, c in system.components.items()}

    def _ticks(self, component) -> int:
        """Its period in base steps (h = base * ticks, as timegrid.Schedule.step_size)."""
        return 1 if component.period is None else int(round(component.period / self.base))

    def run(self) -> float:
        """Seconds per 1 ms tick."""
        start, base, n_steps, every = self.start, self.base, self.n_steps, self.every
        fmus = self.fmus
        cmd, sh, ctl, pl = fmus["command"], fmus["shaper"], fmus["controller"], fmus["plant"]
        i_cmd = cmd.out_index["command"]
        i_ref = sh.out_index["reference"]
        i_hub, i_rate = pl.out_index["hub_angle"], pl.out_index["hub_rate"]
        i_tq = ctl.out_index["torque"]
        c_ref, c_hub, c_rate = ctl.in_index["reference"], ctl.in_index["hub_angle"], ctl.in_index["hub_rate"]
        c_double, direct = ctypes.c_double, self.direct
        true = ctypes.c_int(1) if direct else 1
        t0 = time.perf_counter()
        for k in range(n_steps + 1):
            t = start + k * base
            due_ctl = k % every == 0
            cmd.get(cmd.c, cmd.out_vr, cmd.n_out, cmd.out_buf)
            pl.get(pl.c, pl.out_vr, pl.n_out, pl.out_buf)
            sh.in_buf[0] = cmd.out_buf[i_cmd]
            sh.set(sh.c, sh.in_vr, sh.n_in, sh.in_buf)
            sh.get(sh.c, sh.out_vr, sh.n_out, sh.out_buf)
            if due_ctl:
                ctl.in_buf[c_ref] = sh.out_buf[i_ref]
                ctl.in_buf[c_hub] = pl.out_buf[i_hub]
                ctl.in_buf[c_rate] = pl.out_buf[i_rate]
                ctl.set(ctl.c, ctl.in_vr, ctl.n_in, ctl.in_buf)
                ctl.get(ctl.c, ctl.out_vr, ctl.n_out, ctl.out_buf)
            pl.in_buf[0] = ctl.out_buf[i_tq]
            pl.set(pl.c, pl.in_vr, pl.n_in, pl.in_buf)
            if k == n_steps:
                break
            t_arg = c_double(t) if direct else t
            cmd.step(cmd.c, t_arg, cmd.h, true)
            sh.step(sh.c, t_arg, sh.h, true)
            pl.step(pl.c, t_arg, pl.h, true)
            if due_ctl:
                ctl.step(ctl.c, t_arg, ctl.h, true)
        return (time.perf_counter() - t0) / n_steps

    def close(self) -> None:
        for f in self.fmus.values():
            f.inst.close()


def hand_loop(system) -> float:
    loop = HandLoop(system, direct=True)
    try:
        return loop.run()
    finally:
        loop.close()


def master_loop(system) -> float:
    result = run_master(system, sinks=())
    return result.loop_time_s / result.steps_done


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--stop-time", type=float, default=2.0)
    parser.add_argument("--native", action="store_true", help="every component on its native twin")
    args = parser.parse_args(argv)
    system = configured_system(args.stop_time, args.native)
    master_loop(system), hand_loop(system)      # warm up (imports, first builds of the ZOH matrices)
    rows = []
    for _ in range(args.rounds):
        m, h = master_loop(system), hand_loop(system)
        rows.append((m, h, m / h))
    m = min(r[0] for r in rows)       # best round: the least disturbed by the machine's other load
    h = min(r[1] for r in rows)
    ratio = statistics.median(r[2] for r in rows)
    macro = 5
    what = "the native set" if args.native else "the C plant"
    print(f"smsi with {what}, {args.stop_time:g} s at 1 ms, no logging; best of {args.rounds} rounds")
    print(f"{'':<26}{'per 1 ms tick':>14}{'per 5 ms macro step':>22}")
    print(f"{'hand-written raw loop':<26}{h * 1e6:11.1f} us{h * macro * 1e6:19.1f} us")
    print(f"{'orchestrator (run_master)':<26}{m * 1e6:11.1f} us{m * macro * 1e6:19.1f} us")
    print(f"{'ratio of the best rounds':<26}{m / h:12.2f} x   (target <= 1.3)")
    low, high = min(r[2] for r in rows), max(r[2] for r in rows)
    print(f"{'median per-round ratio':<26}{ratio:12.2f} x   (per-round {low:.2f} .. {high:.2f})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
