"""The co-simulation master: runs a System of FMI 2.0 co-simulation FMUs (a library; the CLI is a layer on top).

    result = run_master(system, sinks=[CsvSink(dir)], sets=["plant.tip_mass=0.1"], algorithm="jacobi")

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
errors
    fmi2Error / fmi2Fatal from any call (and fmi2Discard from doStep), or a non-finite output, raise
    SimulationError naming the component, the call or output and the time, quoting the FMU's last log
    message. Sinks receive everything logged up to the failure and are closed; every instance is
    terminated (unless fmi2Fatal) and freed in all cases.
determinism
    No wall-clock value reaches the sinks; the same run gives bit-identical results.
"""
from __future__ import annotations

import copy
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterable, Mapping, Protocol, Sequence

from .errors import SimulationError, SmsiError, SystemDescriptionError
from .fmu_instance import (FmuInstance, SETTABLE_CAUSALITIES, check_value, connector_mismatch,
                           first_non_finite, fmt_time, parse_value, read_model_description, type_name)
from .sinks import Sink
from .schedule import Schedule, dependency_order, feedthrough_edges, make_schedule
from .system import System

ALGORITHMS = ("gauss-seidel", "jacobi")
# Precompute the due-lists of a whole macro cycle when it is at most this many ticks long.
_MAX_PRECOMPUTED_PHASES = 4096


class Pacer(Protocol):
    def wait_until(self, sim_time: float) -> None: ...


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
    wall_time_s: float = 0.0            # everything: instantiation, initialisation, loop, clean-up
    loop_time_s: float = 0.0            # the communication-point loop only
    error: str | None = None
    fmu_messages: dict[str, list[tuple[int, str, str]]] = field(default_factory=dict)

    @property
    def columns(self) -> list[str]:
        return [f"{c}.{v}" for c, names in self.outputs.items() for v in names]


# --- overrides ---------------------------------------------------------------------------------------

def _split_assignment(text: str, what: str) -> tuple[str, str]:
    if "=" not in text:
        raise SmsiError(f"{what} {text}: expected NAME=VALUE")
    left, right = text.split("=", 1)
    return left.strip(), right.strip()


def parse_replacements(replace) -> dict[str, Path]:
    """{component: path} from a mapping or from 'COMPONENT=PATH.fmu' strings."""
    if not replace:
        return {}
    if isinstance(replace, Mapping):
        return {str(k): Path(v) for k, v in replace.items()}
    out = {}
    for item in replace:
        if isinstance(item, (tuple, list)):
            name, path = item
        else:
            name, path = _split_assignment(str(item), "--replace")
        out[str(name)] = Path(path)
    return out


def _split_name(name: str, system: System, origin: str) -> tuple[str, str]:
    comp, dot, var = name.partition(".")
    if not dot or not comp or not var:
        raise SmsiError(f"{origin}: '{name}' is not COMPONENT.VARIABLE")
    if comp not in system.components:
        known = ", ".join(system.components)
        raise SmsiError(f"{origin}: no component '{comp}' in system '{system.name}' (components: {known})")
    return comp, var


def read_parameter_file(path: Path) -> dict[str, Any]:
    """name -> value from an .ssv file (names 'component.variable')."""
    from .ssv import read_ssv

    path = Path(path)
    if not path.is_file():
        raise SmsiError(f"parameter file not found: {path}")
    return dict(read_ssv(path))


def configure(system: System, *, replace=None, sets: Iterable[str] = (), parameters=None,
              stop_time: float | None = None, step: float | None = None,
              algorithm: str | None = None) -> tuple[System, dict[str, Any]]:
    """Apply replacements and overrides to a copy of `system` and check them against the FMUs.

    Precedence: SSD bindings < parameter file (.ssv, names 'component.variable') < `sets`
    ('component.variable=value', parsed per the variable's declared type). Returns the new system and
    the model descriptions by component name.
    """
    system = copy.deepcopy(system)
    for name, path in parse_replacements(replace).items():
        if name not in system.components:
            raise SmsiError(f"--replace {name}={path}: no component '{name}' in system '{system.name}'")
        md = read_model_description(path, f"--replace {name}={path}")
        problem = connector_mismatch(system.components[name].connectors, md, Path(path).name)
        if problem:
            raise SmsiError(f"--replace {name}={path}: component '{name}': {problem}")
        system.components[name].source = Path(path)
    mds = {}
    for name, comp in system.components.items():
        md = read_model_description(comp.source, f"{system.source}: component '{name}'")
        problem = connector_mismatch(comp.connectors, md, Path(comp.source).name)
        if problem:
            raise SystemDescriptionError(f"{system.source}: component '{name}': {problem}")
        mds[name] = md

    def variable(comp: str, var: str, origin: str):
        v = next((x for x in mds[comp].modelVariables if x.name == var), None)
        if v is None:
            raise SmsiError(f"{origin}: component '{comp}' has no variable '{var}'")
        if v.causality not in SETTABLE_CAUSALITIES or v.variability == "constant":
            raise SmsiError(f"{origin}: '{comp}.{var}' is a {v.variability} {v.causality}; "
                            f"only parameters and inputs can be set")
        return v

    for name, comp in system.components.items():
        for var, value in comp.parameters.items():
            v = variable(name, var, f"{system.source}: binding")
            comp.parameters[var] = check_value(v, value, f"{name}.{var}")
    def override(full: str, origin: str, convert) -> None:
        """Bind component.variable to convert(model variable), the error prefixed by its origin."""
        comp, var = _split_name(full, system, origin)
        v = variable(comp, var, origin)
        try:
            system.components[comp].parameters[var] = convert(v)
        except SmsiError as e:
            raise SmsiError(f"{origin}: {e}") from None

    if parameters is not None:
        for full, value in read_parameter_file(parameters).items():
            override(full, f"{parameters}", lambda v: check_value(v, value, full))
    for item in sets:
        left, text = _split_assignment(item, "--set")
        override(left, f"--set {item}", lambda v: parse_value(v, text, left))
    if stop_time is not None:
        system.stop_time = float(stop_time)
    if step is not None:
        system.step = float(step)
    if algorithm is not None:
        system.algorithm = algorithm
    system.algorithm = normalise_algorithm(system.algorithm)
    return system, mds


def normalise_algorithm(name: str) -> str:
    a = str(name).strip().lower().replace("_", "-")
    if a in ("gauss-seidel", "gaussseidel", "gs"):
        return "gauss-seidel"
    if a == "jacobi":
        return "jacobi"
    raise SmsiError(f"unknown algorithm {name!r}; known: {', '.join(ALGORITHMS)}")


# --- the run -----------------------------------------------------------------------------------------

class _Node:
    """One component in the run loop: instance, port groups, transfers (connections into it)."""
    __slots__ = ("name", "inst", "c", "outs", "ins", "transfers", "ft", "late", "h", "dostep",
                 "names")

    def __init__(self, name, inst):
        self.name = name
        self.inst = inst
        self.c = None
        self.outs = []        # PortGroups read
        self.ins = []         # PortGroups set
        self.transfers = []   # (src_buf, src_i, dst_buf, dst_i, factor, offset) ; factor None = copy
        self.ft = False       # has direct feedthrough from a connected input
        self.late = False     # an input's source is evaluated after it (re-set in phase 3)
        self.h = 0.0
        self.dostep = None
        self.names = []

    def read(self, t):
        c = self.c
        for g in self.outs:
            status = g.fn(c, g.vrs, g.n, g.buf)
            if status > 1:
                self.inst.check(status, f"get outputs ({', '.join(g.names)})", t)
            if g.type == "Real":
                s = sum(g.buf)           # NaN or inf anywhere makes s - s NaN: one C-level pass
                if s - s != 0.0:
                    self._non_finite(g, t)

    def _non_finite(self, g, t):
        bad = first_non_finite(g.names, g.buf)
        if bad is not None:
            word = "NaN" if bad[1] != bad[1] else ("+inf" if bad[1] > 0 else "-inf")
            raise SimulationError(f"component '{self.name}' output '{bad[0]}' is {word} at t={fmt_time(t)} s")

    def write(self, t):
        for sb, si, db, di, f, o in self.transfers:
            db[di] = sb[si] if f is None else sb[si] * f + o
        c = self.c
        for g in self.ins:
            status = g.fn(c, g.vrs, g.n, g.buf)
            if status > 1:
                self.inst.check(status, f"set inputs ({', '.join(g.names)})", t)

    def values(self):
        if len(self.outs) == 1:
            return self.outs[0].buf[:]
        out = []
        for g in self.outs:
            out.extend(g.buf[:])
        return out


class _Plan:
    __slots__ = ("pre", "eval", "post", "stepped")

    def __init__(self, pre, ev, post, stepped):
        self.pre, self.eval, self.post, self.stepped = pre, ev, post, stepped


def _build_nodes(system: System, mds: dict) -> tuple[list[_Node], dict[str, set[str]], dict[str, list[str]]]:
    where = str(system.source)
    nodes = {}
    for name, comp in system.components.items():
        nodes[name] = _Node(name, FmuInstance(name, comp.source, md=mds[name]))
    outputs: dict[str, list[str]] = {}
    for name, comp in system.components.items():
        inst = nodes[name].inst
        declared = [c.name for c in comp.connectors if c.kind == "output"]
        if not comp.connectors:
            declared = [v.name for v in inst.md.modelVariables if v.causality == "output"]
        outputs[name] = [n for n in declared if type_name(inst.variables[n]) != "String"]
    # connections: validate and find each destination input
    dests: dict[str, list] = {n: [] for n in nodes}
    seen_inputs = {}
    for c in system.connections:
        label = f"{where}: connection {c.start_element}.{c.start_connector} -> {c.end_element}.{c.end_connector}"
        for elem in (c.start_element, c.end_element):
            if elem not in nodes:
                raise SystemDescriptionError(f"{label}: no component '{elem}'")
        sv = nodes[c.start_element].inst.variables.get(c.start_connector)
        dv = nodes[c.end_element].inst.variables.get(c.end_connector)
        if sv is None or dv is None:
            missing = f"{c.start_element}.{c.start_connector}" if sv is None else f"{c.end_element}.{c.end_connector}"
            raise SystemDescriptionError(f"{label}: no variable '{missing}'")
        if sv.causality != "output" or dv.causality != "input":
            raise SystemDescriptionError(f"{label}: must connect an output to an input "
                                         f"(got {sv.causality} -> {dv.causality})")
        if type_name(sv) != type_name(dv) or type_name(sv) == "String":
            raise SystemDescriptionError(f"{label}: cannot connect {type_name(sv)} to {type_name(dv)}")
        if type_name(sv) != "Real" and (c.factor != 1.0 or c.offset != 0.0):
            raise SystemDescriptionError(f"{label}: a linear transformation needs Real connectors")
        key = (c.end_element, c.end_connector)
        if key in seen_inputs:
            raise SystemDescriptionError(f"{label}: input '{c.end_element}.{c.end_connector}' is already "
                                         f"connected to {seen_inputs[key]}")
        seen_inputs[key] = f"{c.start_element}.{c.start_connector}"
        if c.start_connector not in outputs[c.start_element]:
            outputs[c.start_element].append(c.start_connector)
        dests[c.end_element].append(c)
    feedthrough = {}
    for name, node in nodes.items():
        inst = node.inst
        node.outs = inst.port_group_list(outputs[name], setter=False) if outputs[name] else []
        node.names = [n for g in node.outs for n in g.names]
        outputs[name] = node.names
        in_names = [c.end_connector for c in dests[name]]
        node.ins = inst.port_group_list(in_names, setter=True) if in_names else []
        connected = set(in_names)
        feedthrough[name] = inst.outputs_feedthrough(node.names) & connected
        node.ft = bool(feedthrough[name])
    for name, node in nodes.items():
        for c in dests[name]:
            src = nodes[c.start_element]
            sg = next(g for g in src.outs if c.start_connector in g.names)
            dg = next(g for g in node.ins if c.end_connector in g.names)
            ident = c.factor == 1.0 and c.offset == 0.0
            node.transfers.append((sg.buf, sg.names.index(c.start_connector), dg.buf,
                                   dg.names.index(c.end_connector),
                                   None if ident else float(c.factor), float(c.offset)))
    return list(nodes.values()), feedthrough, outputs


def _plans(nodes_in_order: list[_Node], schedule: Schedule, algorithm: str) -> list[_Plan] | None:
    """One _Plan per tick phase of the macro cycle (None if the cycle is too long to precompute)."""
    if schedule.macro_ticks > _MAX_PRECOMPUTED_PHASES:
        return None
    cache = {}
    plans = []
    for k in range(schedule.macro_ticks):
        mask = tuple(k % schedule.periods[n.name] == 0 for n in nodes_in_order)
        if mask not in cache:
            cache[mask] = _make_plan(nodes_in_order, mask, algorithm)
        plans.append(cache[mask])
    return plans


def _make_plan(nodes_in_order, mask, algorithm) -> _Plan:
    """Which due components are read (pre), evaluated in order (eval) and have inputs set (post)."""
    due = [n for n, d in zip(nodes_in_order, mask) if d]
    if algorithm == "jacobi":
        return _Plan([], due, [], due)
    pre = [n for n in due if not n.ft]
    ev = [n for n in due if n.ft]
    post = [n for n in due if (not n.ft or n.late) and (n.ins or n.transfers)]   # nothing to set: skip
    return _Plan(pre, ev, post, due)


def _mark_late(nodes_in_order: list[_Node], sources: dict[str, set[str]]) -> None:
    pos = {n.name: i for i, n in enumerate(nodes_in_order)}
    by_name = {n.name: n for n in nodes_in_order}
    for n in nodes_in_order:
        if n.ft:
            n.late = any(by_name[s].ft and pos[s] > pos[n.name] for s in sources[n.name])


def _gs_evaluate(plan: _Plan, t: float) -> None:
    for n in plan.pre:
        n.read(t)
    for n in plan.eval:
        n.write(t)
        n.read(t)
    for n in plan.post:
        n.write(t)


def run_master(system: System, *, sinks: Sequence[Sink] = (), pacer: Pacer | None = None,
               replace=None, sets: Iterable[str] = (), parameters=None,
               stop_time: float | None = None, step: float | None = None, algorithm: str | None = None,
               progress: Callable[[int, int], None] | None = None, logging_on: bool = True,
               meta_extra: Mapping[str, Any] | None = None) -> MasterResult:
    """Run `system` to its stop time, writing every communication point to `sinks`.

    replace: {component: path} or ['COMPONENT=PATH.fmu']; the new FMU must provide every connector the
    SSD declares for that component (same name, causality, type). sets: ['component.variable=value'].
    parameters: an .ssv file with names 'component.variable'. stop_time, step, algorithm override the
    system's. pacer.wait_until(t) is called once per communication point before anything is set or
    stepped (real-time pacing); progress(k, n) is called now and then with the tick reached.
    Raises SmsiError (SystemDescriptionError before the run, SimulationError during it, with the
    partial MasterResult as `.result`).
    """
    sets = list(sets)
    system, mds = configure(system, replace=replace, sets=sets, parameters=parameters,
                            stop_time=stop_time, step=step, algorithm=algorithm)
    schedule = make_schedule(system)
    where = str(system.source)
    nodes, feedthrough, outputs = _build_nodes(system, mds)
    names = [n.name for n in nodes]
    edges = feedthrough_edges(system.connections, feedthrough)
    order = dependency_order(names, edges, where)
    by_name = {n.name: n for n in nodes}
    ordered = [by_name[n] for n in order]
    sources = {n: {c.start_element for c in system.connections if c.end_element == n} for n in names}
    _mark_late(ordered, sources)
    algo = system.algorithm
    plans = _plans(ordered, schedule, algo)
    init_plan = _make_plan(ordered, tuple(True for _ in ordered), "gauss-seidel")
    for n in nodes:
        n.h = schedule.step_size(n.name)

    params = {f"{c}.{v}": val for c, comp in system.components.items() for v, val in comp.parameters.items()}
    units = {}
    for n in nodes:
        for v in n.names:
            var = n.inst.variables[v]
            unit = var.unit or (var.declaredType.unit if var.declaredType is not None else None)
            if unit:
                units[f"{n.name}.{v}"] = unit
    result = MasterResult(system=system, schedule=schedule, algorithm=algo, order=order,
                          parameters=params, outputs={n.name: list(n.names) for n in nodes}, units=units)
    meta = {
        "scenario": system.name, "source": str(system.source), "algorithm": algo,
        "start_time": schedule.start_time, "stop_time": schedule.stop_time,
        "base_step": schedule.base_step, "macro_step": schedule.macro_step, "n_steps": schedule.n_steps,
        "periods": {n: schedule.step_size(n) for n in names}, "order": order,
        "parameters": params, "outputs": result.outputs, "units": units,
        "output_types": {n.name: [g.type for g in n.outs for _ in g.names] for n in nodes},
        "ssd_name": None, "ssd_text": None,
        "overrides": {"replace": {k: str(v) for k, v in parse_replacements(replace).items()},
                      "sets": list(sets), "parameters": str(parameters) if parameters is not None else None,
                      "stop_time": stop_time, "step": step, "algorithm": algorithm},
    }
    meta["ssd_name"], meta["ssd_text"] = _ssd_text(system.source)
    if meta_extra:
        meta.update(meta_extra)

    opened: list = []
    wall0 = time.perf_counter()
    logged = [n for n in nodes if n.outs]
    n_steps = schedule.n_steps
    start, base = schedule.start_time, schedule.base_step
    t = start
    k = points = steps = 0
    try:
        for s in sinks:
            s.open(system, meta)
            opened.append(s)
        # -- instantiate and initialise -------------------------------------------------------------
        for n in nodes:
            n.inst.instantiate(logging_on=logging_on)
            n.c = n.inst.component
            n.dostep = n.inst.raw("fmi2DoStep")
            n.inst.bind(n.outs + n.ins)
        for n in nodes:
            n.inst.setup_experiment(start)
        for n in nodes:
            for var, value in system.components[n.name].parameters.items():
                n.inst.set_value(var, value)
        for n in nodes:
            n.inst.enter_initialization_mode()
        _gs_evaluate(init_plan, start)
        for n in nodes:
            n.inst.exit_initialization_mode()
        # -- the loop --------------------------------------------------------------------------------
        every = max(1, n_steps // 200)
        if progress:
            progress(0, n_steps)
        jacobi = algo == "jacobi"
        macro = schedule.macro_ticks
        cache: dict = {}
        loop0 = time.perf_counter()
        for k in range(n_steps + 1):
            t = start + k * base
            if pacer is not None:
                pacer.wait_until(t)
            if plans is not None:
                plan = plans[k % macro]
            else:
                mask = tuple(k % schedule.periods[n.name] == 0 for n in ordered)
                plan = cache.get(mask)
                if plan is None:
                    plan = cache[mask] = _make_plan(ordered, mask, algo)
            if jacobi:
                # snapshot semantics: fill every due input buffer before any output is read
                for n in plan.eval:
                    for sb, si, db, di, f, o in n.transfers:
                        db[di] = sb[si] if f is None else sb[si] * f + o
                for n in plan.eval:
                    c = n.c
                    for g in n.ins:
                        status = g.fn(c, g.vrs, g.n, g.buf)
                        if status > 1:
                            n.inst.check(status, f"set inputs ({', '.join(g.names)})", t)
                    n.read(t)
            else:
                _gs_evaluate(plan, t)
            if opened:
                values = {n.name: n.values() for n in logged}
                for s in opened:
                    s.write(t, values)
            points = k + 1
            if k == n_steps:
                break
            for n in plan.stepped:
                status = n.dostep(n.c, t, n.h, 1)
                if status:
                    n.inst.check(status, "doStep", t)
            steps = k + 1
            if progress and steps % every == 0:
                progress(steps, n_steps)
        result.loop_time_s = time.perf_counter() - loop0
        if progress and n_steps % every:
            progress(n_steps, n_steps)
    except SmsiError as e:
        result.error = str(e)
        e.result = result
        raise
    except Exception as e:  # an unexpected failure (a sink, a bug): recorded, re-raised as it is
        result.error = f"{type(e).__name__}: {e}"
        try:
            e.result = result
        except AttributeError:
            pass
        raise
    finally:
        result.points_logged, result.steps_done = points, steps
        result.wall_time_s = time.perf_counter() - wall0
        for n in nodes:
            result.fmu_messages[n.name] = list(n.inst.messages)
            n.inst.close()
        close_errors = []
        for s in opened:
            try:
                s.close()
            except Exception as e:  # keep closing the others; report after
                close_errors.append(e)
        if close_errors and result.error is None:
            raise SmsiError(f"cannot finalise results: {close_errors[0]}")
    return result


def _ssd_text(source) -> tuple[str | None, str | None]:
    """(file name, text) of the system description the run came from, for the MCAP attachment."""
    if not source:
        return None, None
    p = Path(source)
    try:
        if p.suffix.lower() == ".ssp":
            import zipfile
            with zipfile.ZipFile(p) as zf:
                return "SystemStructure.ssd", zf.read("SystemStructure.ssd").decode("utf-8")
        if p.is_file():
            return p.name, p.read_text(encoding="utf-8")
    except (OSError, KeyError, ValueError):
        pass
    return None, None
