"""`--vary` syntax and the samples it draws: reproducible from (seed, sample index) alone."""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from smsi.orchestrate.errors import SmsiError
from smsi.orchestrate.studies.vary import draw, parse_vary, resolve, unit_draws


def test_the_four_forms():
    s = parse_vary("plant.youngs_modulus=+-10%")
    assert (s.name, s.kind, s.relative, s.a) == ("plant.youngs_modulus", "uniform", True, 10.0)
    v = resolve(s, 62.5e9)
    assert (v.low, v.high, v.nominal) == (62.5e9 * 0.9, 62.5e9 * 1.1, 62.5e9)
    v = resolve(parse_vary("plant.tip_mass=0.02:0.08"), None)
    assert (v.kind, v.low, v.high) == ("uniform", 0.02, 0.08)
    v = resolve(parse_vary("plant.tip_mass~0.05,0.01"), None)
    assert (v.kind, v.mean, v.std) == ("normal", 0.05, 0.01)
    v = resolve(parse_vary("plant.hub_inertia~5%"), 2.0)
    assert (v.kind, v.mean, v.std) == ("normal", 2.0, 0.1)
    assert resolve(parse_vary("c.x=-2e-3:1E2"), None).low == -2e-3


@pytest.mark.parametrize("text, needle", [
    ("plant.tip_mass=10%", "expected NAME=+-P%, NAME=LO:HI"),
    ("plant.tip_mass", "expected"),
    ("plant.tip_mass=0.1:0.1", "LO must be below HI"),
    ("plant.tip_mass=+-0%", "percentage must be > 0"),
    ("plant.tip_mass~1,-1", "STD must be > 0"),
    ("plant.tip_mass=inf:1", "expected"),
    ("plant.tip_mass=1e999:2e999", "must be finite"),
])
def test_bad_syntax_is_one_line(text, needle):
    with pytest.raises(SmsiError) as e:
        parse_vary(text)
    assert needle in str(e.value) and text in str(e.value) and "\n" not in str(e.value)


def test_relative_needs_a_nonzero_configured_value():
    with pytest.raises(SmsiError, match="non-zero configured value.*give LO:HI"):
        resolve(parse_vary("plant.tip_mass=+-10%"), 0.0)


def test_samples_depend_on_seed_and_index_only():
    vs = [resolve(parse_vary("a.x=+-10%"), 5.0), resolve(parse_vary("a.y~1,0.5"), None)]
    whole = draw(vs, 7, range(20))
    # any split into batches, in any order, gives the same rows
    parts = np.vstack([draw(vs, 7, [13, 14, 15, 16, 17, 18, 19]), draw(vs, 7, range(13))])
    np.testing.assert_array_equal(np.vstack([parts[7:], parts[:7]]), whole)
    assert not np.array_equal(draw(vs, 8, range(20)), whole)
    # sample i is what SeedSequence(seed).spawn(n)[i] gives: numpy's documented stream splitting
    child = np.random.SeedSequence(7).spawn(20)[11]
    u = np.random.default_rng(child).random(2) + 2.0 ** -54
    np.testing.assert_array_equal(unit_draws(7, 11, 2), u)
    # changing one variable's distribution leaves the other's draws alone
    other = draw([vs[0], resolve(parse_vary("a.y=0:1"), None)], 7, range(20))
    np.testing.assert_array_equal(other[:, 0], whole[:, 0])


def test_distributions():
    """Uniform within its bounds with the right mean; normal with the right moments (KS test): n = 4000,
    tolerances of 5 standard errors, fixed seed (deterministic)."""
    n = 4000
    u = draw([resolve(parse_vary("a.x=0.02:0.08"), None)], 3, range(n))[:, 0]
    assert u.min() > 0.02 and u.max() < 0.08
    assert abs(u.mean() - 0.05) < 5 * 0.06 / math.sqrt(12 * n)
    z = draw([resolve(parse_vary("a.x~10,2"), None)], 3, range(n))[:, 0]
    assert abs(z.mean() - 10) < 5 * 2 / math.sqrt(n)
    assert abs(z.std() - 2) < 5 * 2 / math.sqrt(2 * n)
    assert stats.kstest((z - 10) / 2, "norm").pvalue > 1e-3


def test_seed_must_be_a_non_negative_integer():
    v = [resolve(parse_vary("a.x=0:1"), None)]
    for bad in (-1, 1.5, True):
        with pytest.raises(SmsiError, match="--seed"):
            draw(v, bad, [0])
