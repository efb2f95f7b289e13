"""`smsi design shaper|smc`: the paper's design math from the command line (table, or JSON with --json)."""
from __future__ import annotations

import json

from .errors import SmsiError


def add_design_parser(sub) -> None:
    design = sub.add_parser("design", help="design an input shaper or a sliding-mode controller")
    dsub = design.add_subparsers(dest="what", required=True, metavar="WHAT")

    shaper = dsub.add_parser("shaper", help="impulse sequence for one or more modes")
    shaper.add_argument("--type", default="zvd", help="shaper type (zv, zvd, zvdd, ei, ei2, ...)")
    shaper.add_argument("--mode", action="append", required=True, metavar="WN:ZETA",
                        help="undamped natural frequency (rad/s) and damping ratio; repeat for several modes")
    shaper.add_argument("--step", type=float, metavar="AMPLITUDE",
                        help="also print the cumulative command levels of a step of this amplitude")
    shaper.add_argument("--vtol", type=float, help="vibration limit of the EI shapers (default 0.05)")
    shaper.add_argument("--json", action="store_true", help="print JSON")
    shaper.set_defaults(handler=_design_shaper)

    smc = dsub.add_parser("smc", help="sliding surface, equivalent gains K and discrete gains Kd")
    smc.add_argument("--A", required=True, help='state matrix, rows separated by ";" e.g. "0,1;0,-0.0599"')
    smc.add_argument("--B", required=True, help='input matrix, e.g. "0;0.0528"')
    surface = smc.add_mutually_exclusive_group(required=True)
    surface.add_argument("--surface-poles", help="desired sliding poles, comma separated (eq. 6)")
    surface.add_argument("--S", help='the surface matrix S directly, e.g. "7.2919,1"')
    smc.add_argument("--eps", required=True, help="reaching gains (diagonal of eps), comma separated")
    smc.add_argument("--sample-time", type=float, help="also compute Kd for this sample time (s)")
    smc.add_argument("--json", action="store_true", help="print JSON")
    smc.set_defaults(handler=_design_smc)


def _parse_mode(text: str) -> tuple[float, float]:
    try:
        wn, zeta = text.split(":")
        return float(wn), float(zeta)
    except ValueError:
        raise SmsiError(f"--mode {text!r}: expected WN:ZETA, e.g. 31.072:5.3e-4") from None


def _floats(option: str, text: str) -> list[float]:
    try:
        return [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise SmsiError(f"{option} {text!r}: expected comma-separated numbers") from None


def _design_shaper(args) -> int:
    from smsi.fmus.shaper.report import format_table, shaper_report

    options = {} if args.vtol is None else {"vtol": args.vtol}
    try:
        report = shaper_report(args.type, [_parse_mode(m) for m in args.mode], step=args.step, **options)
    except ValueError as error:
        raise SmsiError(f"design shaper: {error}") from None
    print(json.dumps(report, indent=2) if args.json else format_table(report))
    return 0


def _design_smc(args) -> int:
    from smsi.fmus.controller.design import design_report, format_table, parse_matrix

    try:
        A = parse_matrix(args.A, name="--A")
        B = parse_matrix(args.B, name="--B")
        S = parse_matrix(args.S, name="--S") if args.S else None
        poles = _floats("--surface-poles", args.surface_poles) if args.surface_poles else None
        report = design_report(A, B, surface_poles=poles, S=S, eps=_floats("--eps", args.eps),
                               sample_time=args.sample_time)
    except ValueError as error:
        raise SmsiError(f"design smc: {error}") from None
    print(json.dumps(report, indent=2) if args.json else format_table(report))
    return 0
