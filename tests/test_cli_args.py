"""Argument forms that argparse alone gets wrong."""
from smsi.orchestrate.cli import _bare_optional_values, build_parser


def test_realtime_before_the_scenario_keeps_the_scenario():
    args = build_parser().parse_args(_bare_optional_values(["run", "--realtime", "smsi", "--out", "d"]))
    assert (args.system, args.realtime) == ("smsi", 1.0)


def test_realtime_with_a_factor():
    args = build_parser().parse_args(_bare_optional_values(["run", "--realtime", "2.5", "sm", "--out", "d"]))
    assert (args.system, args.realtime) == ("sm", 2.5)
    args = build_parser().parse_args(_bare_optional_values(["run", "sm", "--out", "d", "--realtime"]))
    assert (args.system, args.realtime) == ("sm", 1.0)
