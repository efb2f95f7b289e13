"""The co-simulation master: runs a System of FMI 2.0 co-simulation FMUs (a library; the CLI is a layer on top).

    result = run_master(system, sinks=[CsvSink(dir)], sets=["plant.tip_mass=0.1"], algorithm="jacobi")

It composes four modules, one job each: configure.py (replacements and overrides, checked against the
FMUs), timegrid.py (base step, periods and ticks), plan.py (port groups, transfers, evaluation order and
the phase of every tick) and loop.py (instantiate, initialise, step). This docstring is where the
semantics they implement together are written down.

Semantics
---------
* Signals are piecewise constant between communication points (zero-order hold). Communication points
  are t_k = start + k * h (integer tick count k = 0..N, never a float accumulation), h the base step.
* FMI 2 co-simulation: inputs set before doStep(t, h_i) hold over [t, t + h_i); after doStep the FMU's
  outputs are its values at t + h_i. A component has *direct feedthrough* from an input when an output
  lists that input in ModelStructure/Outputs `dependencies` (no attribute = depends on every input):
  setting that input at a communication point changes the output at the same point. A sampled
  controller is such a component (u(t_k) is computed from the measurement at t_k); the plant is not.
* Outputs are read when a component is due, before its inputs are set (for a component just stepped
  over [t_{k-p}, t_k) that is its value at t_k), and again after its inputs are set if it has
  feedthrough. The values logged at t_k are the values every output holds at t_k.

gauss-seidel (default)
    At each communication point t: (1) read the outputs of the due components without feedthrough;
    (2) in dependency order (topological order of the feedthrough graph, an edge A -> B for a
    connection A.out -> B.in where B has feedthrough from that input) set each due feedthrough
    component's inputs from its sources' current outputs and read its outputs; (3) set the inputs of
    the remaining due components (those without feedthrough, and any input of a feedthrough component
    whose source comes later in the order); (4) log; (5) doStep(t, h_i) every due component.
    All values logged at t are consistent at t: zero delay across feedthrough, and a
    plant <- controller loop closes with u(t_k) = f(y(t_k)) acting over [t_k, t_k+1).
    A cycle through feedthrough components only is an algebraic loop: error naming the components; a
    cycle broken by a component without feedthrough is fine.
jacobi
    At each communication point every due component's inputs are set from the outputs logged at the
    previous communication point (a snapshot; at the first point, the initial outputs), then its
    outputs are read, and all due components step. Every connection carries a one-step delay
    (u_B(t_k) = y_A(t_{k-1})), including those into feedthrough components; order does not matter.
multi-rate
    Each component has a period (Component.period; None = base step). The base step is the `step`
    override, else System.step, else the smallest period; each period must be an integer multiple of
    it, and so must the run length. A component is due at ticks k that are multiples of its period
    (p_i ticks): only then are its inputs set, its outputs read and doStep(t_k, p_i * h) called; in
    between its outputs hold their last value (a slow component's step is never seen early: its
    result at t_k + p_i h appears when it is next due). All components are due together every
    least-common-multiple of the periods: the macro step, reported in the run summary.
initialisation
    instantiate, setupExperiment(start), bindings / start values / overrides set, enterInitialization
    Mode, one gauss-seidel evaluation (outputs propagated in dependency order), exitInitializationMode.
    An error the FMU logs during exitInitializationMode fails that call whatever status it returned.
errors
    fmi2Error / fmi2Fatal from any call (and fmi2Discard from doStep), or a non-finite output, raise
    SimulationError naming the component, the call or output and the time, quoting the FMU's last log
    message. Sinks receive everything logged up to the failure and are closed; every instance is
    terminated (unless fmi2Fatal) and freed in all cases.
timing
    wall_time_s runs from configuring (reading the FMUs' model descriptions) to the last instance freed
    and the last sink closed, clean-up included; loop_time_s is the communication-point loop alone.
determinism
    No wall-clock value reaches the sinks; the same run gives bit-identical results.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any, Callable, Iterable, Mapping, Sequence

from .configure import configure
from .errors import SmsiError
from .loop import Pacer, Simulation
from .plan import Plan
from .secrets import shown_parameters
from .sinks import Sink
from .system import System
from .timegrid import Schedule, make_schedule


@dataclass
class MasterResult:
    """What a run (or a failed run, attached to its exception as `.result`) did."""
    system: System                       # the system actually run (replacements and overrides applied)
    schedule: Schedule
    algorithm: str
    order: list[str]                     # gauss-seidel evaluation order
    parameters: dict[str, Any]           # 'component.variable' -> value: bindings + overrides, as set
    outputs: dict[str, list[str]]        # component -> logged outputs, in the order sinks receive them
    units: dict[str, str] = field(default_factory=dict)      # 'component.variable' -> unit
    steps_done: int = 0                  # doStep rounds completed
    points_logged: int = 0               # communication points evaluated (and written to any sinks)
    wall_time_s: float = 0.0             # configure to clean-up, everything (see the module docstring)
    loop_time_s: float = 0.0             # the communication-point loop only
    loop: str | None = None              # which loop ran the ticks: "c" or "python" (loop.Simulation)
    loop_note: str | None = None         # why the Python loop ran, when it did
    error: str | None = None
    fmu_messages: dict[str, list[tuple[int, str, str]]] = field(default_factory=dict)

    @property
    def columns(self) -> list[str]:
        return [f"{c}.{v}" for c, names in self.outputs.items() for v in names]


def run_master(system: System, *, sinks: Sequence[Sink] = (), pacer: Pacer | None = None,
               replace=None, sets: Iterable[str] = (), parameters=None,
               stop_time: float | None = None, step: float | None = None, algorithm: str | None = None,
               progress: Callable[[int, int], None] | None = None, logging_on: bool = True,
               meta: Mapping[str, Any] | None = None, loop: str = "auto") -> MasterResult:
    """Run `system` to its stop time, writing every communication point to `sinks`.

    replace: {component: path} or ['COMPONENT=PATH.fmu']; the new FMU must provide every connector the
    SSD declares for that component (same name, causality, type). sets: ['component.variable=value'].
    parameters: an .ssv file with names 'component.variable'. stop_time, step, algorithm override the
    system's. pacer.wait_until(t) is called once per communication point before anything is set or
    stepped (real-time pacing); an SmsiError it raises ends the run after that point is evaluated and
    logged (the FMUs have stepped to t already); progress(k, n) is called now and then with the tick
    reached. Sinks are opened with the plan's facts (outputs, units, periods, ...), the parameters, and
    `meta` (the caller's description of the run), and always closed. loop: auto | python | c (see
    loop.Simulation).
    Raises SmsiError (SystemDescriptionError before the run, SimulationError during it, with the
    partial MasterResult as `.result`).
    """
    wall0 = time.perf_counter()
    system, mds = configure(system, replace=replace, sets=list(sets), parameters=parameters,
                            stop_time=stop_time, step=step, algorithm=algorithm)
    plan = Plan(system, mds, make_schedule(system))
    params = shown_parameters({f"{c}.{v}": val for c, comp in system.components.items()
                               for v, val in comp.parameters.items()})          # a key is never recorded
    result = MasterResult(system=system, schedule=plan.schedule, algorithm=plan.algorithm, order=plan.order,
                          parameters=params, outputs=plan.outputs, units=plan.units)
    sink_meta = {"scenario": system.name, "source": str(system.source), **plan.facts(),
                 "parameters": params, **(meta or {})}
    simulation = Simulation(plan, logging_on=logging_on, loop=loop)
    opened: list = []
    try:
        for s in sinks:
            s.open(system, sink_meta)
            opened.append(s)
        simulation.run({name: comp.parameters for name, comp in system.components.items()},
                       sinks=opened, pacer=pacer, progress=progress)
    except SmsiError as e:
        result.error = str(e)
        e.result = result
        _report_fault(opened, plan, simulation.points, result.error)
        raise
    except Exception as e:  # an unexpected failure (a sink, a bug): recorded, re-raised as it is
        result.error = f"{type(e).__name__}: {e}"
        _report_fault(opened, plan, simulation.points, result.error)
        try:
            e.result = result
        except AttributeError:
            pass
        raise
    finally:
        result.points_logged, result.steps_done = simulation.points, simulation.steps
        result.loop_time_s = simulation.loop_time_s
        result.loop, result.loop_note = simulation.loop_ran, simulation.loop_note
        result.fmu_messages = simulation.messages()
        simulation.close()
        close_errors = []
        for s in opened:
            try:
                s.close()
            except Exception as e:  # keep closing the others; report after
                close_errors.append(e)
        result.wall_time_s = time.perf_counter() - wall0
        if close_errors and result.error is None:
            raise SmsiError(f"cannot finalise results: {close_errors[0]}")
    return result


def _report_fault(sinks, plan: Plan, points: int, text: str) -> None:
    """Sinks with a `fault(t, name, message)` method (the MCAP's and the live view's /log) receive the
    error that ends the run, at the last point logged (the start time if none was); never raises."""
    s = plan.schedule
    t = s.start_time + max(points - 1, 0) * s.base_step
    for sink in sinks:
        if hasattr(sink, "fault"):
            try:
                sink.fault(t, "run", text)
            except Exception:  # a sink that cannot take it must not hide the run's own error
                pass
