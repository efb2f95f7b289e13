"""Simulation.run's tick loop compiled to C over the precomputed plan: a benchmark prototype (issue 8).

`CompiledLoop(simulation, lib).run(parameters, sinks)` initialises the Simulation's instances as
Simulation.run does (the same `initialise`), then hands bench/compiled_loop.c a flat table of the
plan's operations (its raw fmi2 function pointers, component handles, value-reference arrays, value
buffers, transfers and step sizes) and runs every tick in C, calling back into Python only to give
the sinks each point. It measures what the master's per-call Python overhead costs once the FMUs are
native; the package's loop stays the Python one. No pacer or progress callback.

`build_shared(source, out_dir)` compiles a bench C file with gcc into a shared library and loads it.
"""
from __future__ import annotations

import ctypes
import subprocess
import time
from pathlib import Path
from typing import Any, Mapping, Sequence

from smsi.orchestrate.loop import Simulation

BENCH = Path(__file__).resolve().parent
# -ffp-contract=off: start + k * base and y * factor + offset round twice, as in Python (no FMA).
GCC_FLAGS = ["-O2", "-fPIC", "-shared", "-std=c99", "-Wall", "-Wextra", "-Werror", "-ffp-contract=off"]

# Operation kinds, in the order of compiled_loop.c's enum.
OP_KINDS = ("get_real", "get_int", "set_real", "set_int", "copy_real", "copy_int", "linear", "step")
KIND = {name: i for i, name in enumerate(OP_KINDS)}
RUN_OK, RUN_FMU_FAILED, RUN_NON_FINITE, RUN_LOG_FAILED = 0, 1, 2, 3


def build_shared(source: Path, out_dir: Path) -> ctypes.CDLL:
    """gcc `source` (a file in bench/) into `out_dir`/lib<stem>.so and load it."""
    out = Path(out_dir) / f"lib{Path(source).stem}.so"
    cmd = ["gcc", *GCC_FLAGS, "-o", str(out), str(source), "-lm"]
    done = subprocess.run(cmd, capture_output=True, text=True)
    if done.returncode:
        raise RuntimeError(f"cannot build {source}: {' '.join(cmd)}\n{done.stderr.strip()}")
    return ctypes.CDLL(str(out))


class Op(ctypes.Structure):
    _fields_ = [("kind", ctypes.c_int), ("fn", ctypes.c_void_p), ("c", ctypes.c_void_p),
                ("vrs", ctypes.c_void_p), ("n", ctypes.c_size_t), ("buf", ctypes.c_void_p),
                ("dst", ctypes.c_void_p), ("factor", ctypes.c_double), ("offset", ctypes.c_double),
                ("h", ctypes.c_double)]


class PhaseOps(ctypes.Structure):
    _fields_ = [("eval_begin", ctypes.c_int), ("eval_end", ctypes.c_int),
                ("step_begin", ctypes.c_int), ("step_end", ctypes.c_int)]


class Failure(ctypes.Structure):
    _fields_ = [("tick", ctypes.c_longlong), ("op", ctypes.c_int), ("status", ctypes.c_int),
                ("bad_index", ctypes.c_int)]


LOG_CALLBACK = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_double)


def load_compiled_loop(out_dir: Path) -> ctypes.CDLL:
    lib = build_shared(BENCH / "compiled_loop.c", out_dir)
    lib.run_ticks.restype = ctypes.c_int
    lib.run_ticks.argtypes = [ctypes.POINTER(Op), ctypes.POINTER(PhaseOps), ctypes.POINTER(ctypes.c_int),
                              ctypes.c_int, ctypes.c_longlong, ctypes.c_double, ctypes.c_double,
                              LOG_CALLBACK, ctypes.POINTER(ctypes.c_longlong),
                              ctypes.POINTER(ctypes.c_longlong), ctypes.POINTER(Failure)]
    return lib


def _address(obj) -> int:
    return ctypes.cast(obj, ctypes.c_void_p).value


def _element(buf, i: int) -> int:
    """Address of element i of a ctypes value buffer."""
    return ctypes.addressof(buf) + i * ctypes.sizeof(buf._type_)


class CompiledLoop:
    """The tick loop of `simulation` (a loop.Simulation) run by compiled_loop.c; see the module docstring."""

    def __init__(self, simulation: Simulation, lib: ctypes.CDLL):
        self.sim = simulation
        self.lib = lib
        self.loop_time_s = 0.0
        self._callback_error: BaseException | None = None

    def _flatten(self):
        """(ops, what each op is: (node, group, call), per-phase ranges, phase index of each tick)."""
        plan = self.sim.plan
        if plan.schedule.macro_ticks > 4096:
            raise ValueError("the prototype needs a precomputed macro cycle (at most 4096 ticks)")
        jacobi = plan.algorithm == "jacobi"
        ops: list[Op] = []
        info: list[tuple] = []

        def add(op, node, group, call):
            ops.append(op)
            info.append((node, group, call))

        def read(n):
            for g in n.outs:
                kind = "get_real" if g.type == "Real" else "get_int"
                add(Op(KIND[kind], _address(g.fn), n.c.value, ctypes.addressof(g.vrs), g.n,
                       ctypes.addressof(g.buf)), n, g, f"get outputs ({', '.join(g.names)})")

        def transfer(n):
            for sb, si, db, di, f, o in n.transfers:
                if f is not None:
                    op = Op(KIND["linear"], None, None, None, 0, _element(sb, si), _element(db, di), f, o)
                elif sb._type_ is ctypes.c_double:
                    op = Op(KIND["copy_real"], None, None, None, 0, _element(sb, si), _element(db, di))
                else:
                    op = Op(KIND["copy_int"], None, None, None, 0, _element(sb, si), _element(db, di))
                add(op, n, None, "transfer")

        def set_inputs(n):
            for g in n.ins:
                kind = "set_real" if g.type == "Real" else "set_int"
                add(Op(KIND[kind], _address(g.fn), n.c.value, ctypes.addressof(g.vrs), g.n,
                       ctypes.addressof(g.buf)), n, g, f"set inputs ({', '.join(g.names)})")

        phases: list[PhaseOps] = []
        index_of: dict[int, int] = {}
        table = []
        for k in range(plan.schedule.macro_ticks):
            phase = plan.phase(k)
            if id(phase) not in index_of:
                begin = len(ops)
                if jacobi:                      # loop._evaluate: every transfer first, then set and read
                    for n in phase.eval:
                        transfer(n)
                    for n in phase.eval:
                        set_inputs(n)
                        read(n)
                else:
                    for n in phase.pre:
                        read(n)
                    for n in phase.eval:
                        transfer(n)
                        set_inputs(n)
                        read(n)
                    for n in phase.post:
                        transfer(n)
                        set_inputs(n)
                middle = len(ops)
                for n in phase.stepped:
                    add(Op(KIND["step"], _address(n.dostep), n.c.value, None, 0, None, None, 0.0, 0.0, n.h),
                        n, None, "doStep")
                index_of[id(phase)] = len(phases)
                phases.append(PhaseOps(begin, middle, middle, len(ops)))
            table.append(index_of[id(phase)])
        return ((Op * len(ops))(*ops), info, (PhaseOps * len(phases))(*phases),
                (ctypes.c_int * len(table))(*table))

    def run(self, parameters: Mapping[str, Mapping[str, Any]], *, sinks: Sequence = ()) -> float:
        """Initialise (Simulation.initialise) and run to the stop time; the loop's seconds."""
        sim = self.sim
        sim.initialise(parameters)
        plan = sim.plan
        schedule = plan.schedule
        ops, info, phases, table = self._flatten()
        logged = [n for n in plan.declared if n.outs]
        self._callback_error = None

        def log(t):
            try:
                values = {n.name: n.values() for n in logged}
                for s in sinks:
                    s.write(t, values)
                return 0
            except BaseException as e:  # never let an exception cross the C boundary: re-raised below
                self._callback_error = e
                return 1

        callback = LOG_CALLBACK(log) if sinks else LOG_CALLBACK()
        points, steps, fail = ctypes.c_longlong(), ctypes.c_longlong(), Failure()
        t0 = time.perf_counter()
        rc = self.lib.run_ticks(ops, phases, table, schedule.macro_ticks, schedule.n_steps,
                                schedule.start_time, schedule.base_step, callback,
                                ctypes.byref(points), ctypes.byref(steps), ctypes.byref(fail))
        self.loop_time_s = sim.loop_time_s = time.perf_counter() - t0
        sim.points, sim.steps = points.value, steps.value
        if rc == RUN_LOG_FAILED:
            raise self._callback_error
        if rc != RUN_OK:
            self._raise(rc, fail, info, schedule.start_time + fail.tick * schedule.base_step)
        return self.loop_time_s

    @staticmethod
    def _raise(rc: int, fail: Failure, info, t: float) -> None:
        """The SimulationError the Python loop raises for this failure (the node's own check)."""
        node, group, call = info[fail.op]
        if rc == RUN_NON_FINITE:
            node._non_finite(group, t)
        else:
            node.inst.check(fail.status, call, t)
        raise RuntimeError(f"compiled loop stopped at t={t} ({call} of {node.name}), but the node's check passed")
