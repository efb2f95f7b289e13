"""Direct FMI calls from the Python loop: a benchmark prototype of a change to plan.Node (issue 8).

fmpy's raw functions carry argtypes, so every call converts each argument through the argument type's
`from_param` (a Python-level method call per argument: about half the cost of a get/set/doStep from
Python once the FMU is native). Called without argtypes, with arguments that are already ctypes
objects of the exact C types (the handle, the VR array, a c_size_t count, the buffer; for doStep two
c_doubles and an fmi2Boolean), ctypes passes them as they are, to the same effect.

`DirectNode` is plan.Node making its calls that way; inside `direct_calls()` a Plan is built with
DirectNodes. It is not in orchestrate/plan.py: in this checkout the change makes
tests/test_hil_fmu.py::test_bad_parameters_fail_initialisation_in_one_line abort at exit in 7 of 16
runs (glibc "corrupted double-linked list" in a library destructor after the run's own error was
reported; 0 of 32 without it) by moving heap blocks around, while memcheck reports the same errors with and
without it (among them pythonfmu's finalizePythonInterpreter reading freed memory at exit): a latent
fault of the Python FMUs' exit path, to be fixed there first.
"""
from __future__ import annotations

import contextlib
import ctypes

from smsi.orchestrate import plan as plan_module

_DIRECT = ctypes.CFUNCTYPE(ctypes.c_int)
_FMI2_TRUE = ctypes.c_int(1)


def direct(fn):
    """`fn` (a ctypes function with argtypes) without its argtypes."""
    return _DIRECT(ctypes.cast(fn, ctypes.c_void_p).value)


class DirectNode(plan_module.Node):
    """plan.Node with direct calls (module docstring); same checks, same order, same values."""
    __slots__ = ("gets", "sets", "h_arg")

    def bind(self) -> None:
        super().bind()
        self.dostep = direct(self.dostep)
        self.h_arg = ctypes.c_double(self.h)
        self.gets = [(direct(g.fn), g.vrs, ctypes.c_size_t(g.n), g.buf, g, g.type == "Real") for g in self.outs]
        self.sets = [(direct(g.fn), g.vrs, ctypes.c_size_t(g.n), g.buf, g) for g in self.ins]

    def read(self, t: float) -> None:
        c = self.c
        for fn, vrs, n, buf, g, real in self.gets:
            status = fn(c, vrs, n, buf)
            if status > 1:
                self.inst.check(status, f"get outputs ({', '.join(g.names)})", t)
            if real:
                s = sum(buf[:])
                if s - s != 0.0:
                    self._non_finite(g, t)

    def set_inputs(self, t: float) -> None:
        c = self.c
        for fn, vrs, n, buf, g in self.sets:
            status = fn(c, vrs, n, buf)
            if status > 1:
                self.inst.check(status, f"set inputs ({', '.join(g.names)})", t)

    def step(self, t: float) -> None:
        status = self.dostep(self.c, ctypes.c_double(t), self.h_arg, _FMI2_TRUE)
        if status:
            self.inst.check(status, "doStep", t)


@contextlib.contextmanager
def direct_calls():
    """Plans built inside are made of DirectNodes."""
    saved = plan_module.Node
    plan_module.Node = DirectNode
    try:
        yield
    finally:
        plan_module.Node = saved
