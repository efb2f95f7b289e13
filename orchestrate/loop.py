"""The communication-point loop: instantiate a Plan's FMUs, initialise them, step them to the stop time.

A `Simulation` owns the FMU instances of one Plan. `run(parameters)` initialises and runs them once;
calling it again resets every instance with fmi2Reset first, so a study (a sweep, a Monte Carlo) pays
for loading and instantiation once per process, not once per sample. `close()` terminates and frees
the instances, always (use it as a context manager).

Initialisation: setupExperiment(start), parameters and start values set, enterInitializationMode, one
Gauss-Seidel evaluation (outputs propagated in dependency order), exitInitializationMode. Then, per
tick k = 0..N: pacer.wait_until(t_k), the tick's phase (read, evaluate, set; see master.py), the sinks
receive every logged output at t_k, and every due component steps over [t_k, t_k + its period).

`loop`: which loop runs those ticks. "auto" (default): the compiled one (compiled_loop.py: the same
ticks in C, bit-identical, returning to Python in chunks) when every FMU is an FMI 2 native library
and the loop library is built or can be; else this module's Python loop, the reason in `loop_note`.
"python" or "c" force one (c when it cannot run: SmsiError). `loop_ran` says which ran.
"""
from __future__ import annotations

import time
from typing import Any, Callable, Mapping, Protocol, Sequence

from .errors import SmsiError
from .plan import Phase, Plan
from .sinks import Sink


class Pacer(Protocol):
    def wait_until(self, sim_time: float) -> None: ...


def _evaluate(phase: Phase, t: float, jacobi: bool) -> None:
    if jacobi:
        # snapshot semantics: every due input buffer is filled before any output is read
        for n in phase.eval:
            n.transfer()
        for n in phase.eval:
            n.set_inputs(t)
            n.read(t)
        return
    for n in phase.pre:
        n.read(t)
    for n in phase.eval:
        n.write(t)
        n.read(t)
    for n in phase.post:
        n.write(t)


class Simulation:
    """The instances of one Plan; see the module docstring."""

    def __init__(self, plan: Plan, logging_on: bool = True, loop: str = "auto"):
        self.plan = plan
        self.logging_on = logging_on
        if loop not in ("auto", "python", "c"):
            raise SmsiError(f"loop must be auto, python or c, got {loop!r}")
        self.loop = loop
        self.loop_ran = None      # "c" or "python", once a run has started its loop
        self.loop_note = None     # why the Python loop ran, when it did
        self._compiled = None     # (the CompiledLoop or None, the note): chosen once per instantiation
        self.instantiated = False
        self.runs = 0
        self.points = 0           # communication points evaluated in the last run
        self.steps = 0            # doStep rounds completed in the last run
        self.loop_time_s = 0.0    # the last run's loop alone

    def __enter__(self) -> "Simulation":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def instantiate(self) -> None:
        for n in self.plan.nodes:
            n.inst.instantiate(logging_on=self.logging_on)
            n.bind()
        self.instantiated = True
        self._compiled = None

    def initialise(self, parameters: Mapping[str, Mapping[str, Any]]) -> None:
        """Instantiate (first run) or reset (later runs), set `parameters` ({component: {var: value}})."""
        if not self.instantiated:
            self.instantiate()
        elif self.runs:
            for n in self.plan.nodes:
                n.inst.reset()
        self.runs += 1
        self.points = self.steps = 0
        start = self.plan.schedule.start_time
        nodes = self.plan.nodes
        for n in nodes:
            n.inst.setup_experiment(start)
        for n in nodes:
            for var, value in parameters.get(n.name, {}).items():
                n.inst.set_value(var, value)
        for n in nodes:
            n.inst.enter_initialization_mode()
        _evaluate(self.plan.init_phase, start, jacobi=False)
        for n in nodes:
            n.inst.exit_initialization_mode()

    def run(self, parameters: Mapping[str, Mapping[str, Any]], *, sinks: Sequence[Sink] = (),
            pacer: Pacer | None = None, progress: Callable[[int, int], None] | None = None) -> None:
        """Initialise with `parameters`, then loop to the stop time writing every point to `sinks`.

        `points` and `steps` say how far it got, also when an error (SmsiError) is raised.
        """
        self.initialise(parameters)
        if self._compiled is None:
            from .compiled_loop import choose
            self._compiled = choose(self, self.loop)
        compiled, self.loop_note = self._compiled
        self.loop_ran = "python" if compiled is None else "c"
        if compiled is not None:
            loop0 = time.perf_counter()
            try:
                return compiled.run(sinks, pacer, progress)
            finally:
                self.loop_time_s = time.perf_counter() - loop0
        plan = self.plan
        schedule = plan.schedule
        n_steps = schedule.n_steps
        start, base = schedule.start_time, schedule.base_step
        logged = [n for n in plan.declared if n.outs]
        jacobi = plan.algorithm == "jacobi"
        phase_of = plan.phase
        every = max(1, n_steps // 200)
        if progress:
            progress(0, n_steps)
        loop0 = time.perf_counter()
        try:
            for k in range(n_steps + 1):
                t = start + k * base
                stop = None
                if pacer is not None:
                    try:
                        pacer.wait_until(t)
                    except SmsiError as e:   # the pacer ends the run here (a signal, --strict): the FMUs
                        stop = e             # have stepped to t, so this point is read and logged first
                phase = phase_of(k)
                _evaluate(phase, t, jacobi)
                if sinks:
                    values = {n.name: n.values() for n in logged}
                    for s in sinks:
                        s.write(t, values)
                self.points = k + 1
                if stop is not None:
                    raise stop
                if k == n_steps:
                    break
                for n in phase.stepped:
                    n.step(t)
                self.steps = k + 1
                if progress and self.steps % every == 0:
                    progress(self.steps, n_steps)
            if progress and n_steps % every:
                progress(n_steps, n_steps)
        finally:
            self.loop_time_s = time.perf_counter() - loop0

    def messages(self) -> dict[str, list[tuple[int, str, str]]]:
        """Every component's collected log messages (status, category, text)."""
        return {n.name: list(n.inst.messages) for n in self.plan.nodes}

    def close(self) -> None:
        """Terminate (unless fmi2Fatal) every instance, then free them; never raises. Terminating all
        first lets a hardware adapter say goodbye to its rig (whose watchdog is counting) without
        waiting for the other FMUs' clean-up."""
        for n in self.plan.nodes:
            n.inst.terminate()
        for n in self.plan.nodes:
            n.inst.close()
        self.instantiated = False
        self._compiled = None
