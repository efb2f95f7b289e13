"""Argument forms that argparse alone gets wrong. Each names a scenario other than the default, so that
a scenario argument lost on the way would fail the check instead of passing as the default."""
from smsi.orchestrate.cli import _bare_optional_values, build_parser
from smsi.orchestrate.scenarios import DEFAULT_SCENARIO


def test_realtime_before_the_scenario_keeps_the_scenario():
    assert DEFAULT_SCENARIO != "pd-zvd"
    args = build_parser().parse_args(_bare_optional_values(["run", "--realtime", "pd-zvd", "--out", "d"]))
    assert (args.system, args.realtime) == ("pd-zvd", 1.0)


def test_the_default_scenario():
    args = build_parser().parse_args(["run", "--out", "d"])
    assert (args.system, args.realtime) == (DEFAULT_SCENARIO, None)


def test_realtime_with_a_factor():
    args = build_parser().parse_args(_bare_optional_values(["run", "--realtime", "2.5", "sm", "--out", "d"]))
    assert (args.system, args.realtime) == ("sm", 2.5)
    args = build_parser().parse_args(_bare_optional_values(["run", "sm", "--out", "d", "--realtime"]))
    assert (args.system, args.realtime) == ("sm", 1.0)
