"""Wall time and real-time factor of the `smsi` scenario (5 s), Python or C plant, with and without logging.

Each configuration runs once per round, configurations interleaved, in one process; medians reported,
and the ratios to the first row taken per round (this machine is shared and noisy).
Usage: python bench/scenario_speed.py [--rounds N]
"""
from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
from smsi.orchestrate.fmu_store import ensure_fmus, fmu_dir, load_system  # noqa: E402
from smsi.orchestrate.run import run  # noqa: E402

CONFIGS = [
    ("C plant, no logging", True, False),
    ("C plant, MCAP + CSV + plots", True, True),
    ("Python plant, no logging", False, False),
    ("Python plant, MCAP + CSV + plots", False, True),
]


def once(c_plant: bool, log: bool) -> float:
    replace = {"plant": fmu_dir() / "plant_c.fmu"} if c_plant else None
    with tempfile.TemporaryDirectory(prefix="smsi_bench_") as out:
        result = run(load_system("smsi"), Path(out), replace=replace, log=log, progress=False)
    return result.summary["wall_time_s"]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=3)
    args = parser.parse_args(argv)
    ensure_fmus()
    once(True, False)   # warm up
    times = {name: [] for name, *_ in CONFIGS}
    for _ in range(args.rounds):
        for name, c_plant, log in CONFIGS:
            times[name].append(once(c_plant, log))
    base = CONFIGS[0][0]
    print(f"smsi scenario, 5 s simulated at a 1 ms base step (5000 steps); median of {args.rounds} rounds")
    print(f"{'configuration':<34}{'wall (s)':>10}{'real-time factor':>18}{'vs first':>10}")
    for name, *_ in CONFIGS:
        wall = statistics.median(times[name])
        ratio = statistics.median(t / b for t, b in zip(times[name], times[base]))
        print(f"{name:<34}{wall:10.3f}{5.0 / wall:17.1f}x{ratio:9.2f}x")
    return 0


if __name__ == "__main__":
    sys.exit(main())
