"""`smsi design auto` as a library call: a configured system's closed-loop modes, and the shaper for them.

    rec = recommend(load_system("smsi"), sets=["plant.tip_mass=0.05"], type="zvd")
    rec.modes, rec.shaper.times, rec.values              # then write_shaper_ssv(path, rec.values)

The modes come from the exact sampled-data model of the loop (loop_model + closed_loop) when the plant
and controller are ours and linear, otherwise from an excitation run of the FMUs (excitation +
modal_id); ``method`` forces one ('model' | 'simulation'). Errors are SmsiError with one line.
"""
from __future__ import annotations

from dataclasses import dataclass, field

from .auto_design import Mode, ModeSelectionError, design_shaper, digitise_choice, select_modes, ssv_values
from ..errors import SmsiError
from .loop_model import NoLinearModel, find_controller, find_plant, find_shaper, linear_loop, parameter
from ..system import System

METHODS = ("auto", "model", "simulation")


@dataclass
class Recommendation:
    system: str
    method: str                       # 'model' | 'simulation'
    source: str                       # what the modes were computed from, one line
    found: list[Mode]                 # every oscillatory closed-loop mode, by frequency
    modes: list[Mode]                 # the shaped ones
    type: str
    shaper: object                    # smsi.fmus.shaper.shapers.Shaper as the shaper FMU will run it
    shaper_component: str
    digitise_period: float
    values: dict                      # 'component.variable' -> value for the .ssv (overrides + shaper)
    notes: list[str] = field(default_factory=list)
    continuous: list[Mode] = field(default_factory=list)   # model path: the continuous-time design loop
    sample_time: float | None = None
    identification: object = None     # simulation path: the modal_id.Identification


def _overrides(configured: System, mds: dict, sets, parameters) -> dict:
    """The values the user's --parameters file and --set gave, as the configured system holds them."""
    from ..configure import read_parameter_file

    names = list(read_parameter_file(parameters)) if parameters is not None else []
    names += [s.split("=", 1)[0].strip() for s in sets]
    out = {}
    for full in names:
        comp, _, var = full.partition(".")
        out[full] = configured.components[comp].parameters[var]
    return out


def _unstable_message(lm) -> str:
    bad = lm.unstable
    parts = []
    for m in bad[:3]:
        zs = f", |z| = {abs(m.z):.9g}" if m.z is not None else ""
        if m.z is not None and m.z.imag == 0 and m.z.real < 0:
            parts.append(f"multiplier z = {m.z.real:.6g} (sign alternating every sample)")
        elif m.oscillatory:
            parts.append(f"{m.wn:.6g} rad/s with zeta {m.zeta:.3g}{zs}")
        else:
            parts.append(f"real pole s = {m.s.real:.6g} 1/s{zs}")
    more = f" (and {len(bad) - 3} more)" if len(bad) > 3 else ""
    return f"the closed loop is unstable: {'; '.join(parts)}{more}; no shaper can fix that"


def recommend(system: System, *, type: str = "zvd", replace=None, sets=(), parameters=None,
              n_modes: int | None = None, max_zeta: float | None = None, method: str = "auto",
              digitise_period: float | None = None) -> Recommendation:
    """See the module docstring. ``digitise_period``: None puts the impulses on the controller's sample
    grid (Murphy-Watanabe, exact at each mode) when the shaper can; 0 designs them off the grid."""
    from smsi.fmus.shaper.shapers import ShaperError, shaper_def

    from ..configure import configure

    if method not in METHODS:
        raise SmsiError(f"--method must be one of {', '.join(METHODS)}, got {method!r}")
    try:
        type = shaper_def(type).name
    except ShaperError as e:
        raise SmsiError(f"--type: {e}") from None
    sets = list(sets)
    configured, mds = configure(system, replace=replace, sets=sets, parameters=parameters)
    plant, controller = find_plant(configured, mds), find_controller(configured, mds)
    if plant is None or controller is None:
        raise SmsiError(f"system '{system.name}' has no plant (input torque; outputs hub_angle, hub_rate, "
                        f"tip_deflection) and controller (inputs reference, hub_angle, hub_rate; output "
                        f"torque) to design for")
    shaper = find_shaper(configured, mds)
    if shaper is None:
        raise SmsiError(f"system '{system.name}' has no shaper component (parameters type, n_modes, wn1, "
                        f"zeta1) to take the design; use a scenario with a shaper, e.g. smsi")
    notes: list[str] = []
    rec_kw: dict = {}

    loop = None
    if method in ("auto", "model"):
        try:
            loop = linear_loop(configured, mds)
        except NoLinearModel as why:
            if method == "model":
                raise SmsiError(f"--method model: no linear model of this loop: {why}") from None
            notes.append(f"no linear model ({why}): modes identified from an excitation run")
    if loop is not None:
        lm = loop.modes()
        if not lm.stable:
            raise SmsiError(_unstable_message(lm))
        found = [Mode(m.wn, m.zeta, m.amplitude) for m in lm.oscillatory]
        cont = loop.continuous_modes()
        rec_kw.update(method="model", source=loop.description, sample_time=loop.sample_time,
                      continuous=[Mode(m.wn, m.zeta, m.amplitude) for m in cont.oscillatory])
        if parameter(configured, mds, controller, "torque_limit") > 0:
            notes.append("the controller's torque_limit is ignored: these are the modes of the unsaturated loop")
    else:
        from .excitation import identify_by_simulation

        exc = identify_by_simulation(system, plant=plant, controller=controller, shaper=shaper,
                                     replace=replace, sets=sets, parameters=parameters)
        ident = exc.identification
        found = [Mode(m.wn, m.zeta, m.amplitude, m.wn_std, m.zeta_std) for m in ident.modes]
        rec_kw.update(method="simulation", identification=ident,
                      source=f"excitation run (shaper passed through), {exc.signal} identified over "
                             f"t = {ident.t0:.4g} .. {ident.t1:.4g} s")
        notes += ident.notes

    try:
        chosen, sel_notes = select_modes(found, max_zeta=max_zeta, n_modes=n_modes)
    except ModeSelectionError as e:
        raise SmsiError(str(e)) from None
    notes += sel_notes

    shaper_vars = {v.name for v in mds[shaper].modelVariables}
    vtol = parameter(configured, mds, shaper, "vtol") if "vtol" in shaper_vars else None
    grid = _controller_grid(configured, mds, controller, loop)
    try:
        digitise_period, why = digitise_choice(digitise_period, grid, chosen, "digitise_period" in shaper_vars,
                                               parameter(configured, mds, shaper, "digitise_period")
                                               if "digitise_period" in shaper_vars else 0.0)
    except ModeSelectionError as e:
        raise SmsiError(str(e)) from None
    if why:
        notes.append(why)
    try:
        design = design_shaper(type, chosen, digitise_period=digitise_period, vtol=vtol)
    except ShaperError as e:
        raise SmsiError(f"shaper '{shaper}': {e}") from None
    values = ssv_values(shaper, type, chosen, extra=_overrides(configured, mds, sets, parameters))
    if "digitise_period" in shaper_vars:
        values[f"{shaper}.digitise_period"] = float(digitise_period)
    return Recommendation(system=system.name, found=found, modes=chosen, type=type, shaper=design,
                          shaper_component=shaper, digitise_period=float(digitise_period), values=values,
                          notes=notes, **rec_kw)


def _controller_grid(system: System, mds: dict, controller: str, loop) -> float | None:
    """The times at which the controller reads its reference: its sample_time (ours), else the period
    the master steps it at (its inputs are set only then)."""
    from .loop_model import OUR_CONTROLLERS, is_ours, _period

    if loop is not None:
        return loop.sample_time
    if is_ours(mds[controller], OUR_CONTROLLERS):
        try:
            return float(parameter(system, mds, controller, "sample_time"))
        except KeyError:
            pass
    return _period(system, controller)


def nearest(modes: list[Mode], wn: float) -> Mode | None:
    return min(modes, key=lambda m: abs(m.wn - wn)) if modes else None


__all__ = ["METHODS", "Recommendation", "recommend", "nearest"]
