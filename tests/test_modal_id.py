"""Modal identification of free responses (orchestrate.design.modal_id) on records with known modes.

The acceptance of the issue: frequency within 0.5 %, damping within 20 %, also with measurement noise
and encoder-like quantisation, two modes closer than the Fourier resolution of the window included.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from smsi.orchestrate.design.modal_id import (NoModeError, TooQuietError, TooShortError, IdentificationError,
                                       free_response_start, identify_free_response, modal_response)


def record(modes, t, real=(), offset=0.0):
    """sum a exp(-zeta wn t) cos(wd t + phase) + sum b exp(-r t) + offset."""
    y = np.full_like(t, offset)
    for wn, zeta, a, ph in modes:
        wd = wn * math.sqrt(1 - zeta ** 2)
        y += a * np.exp(-zeta * wn * t) * np.cos(wd * t + ph)
    for r, b in real:
        y += b * np.exp(-r * t)
    return y


def measured(y, rng, noise=0.0, quantum=0.0):
    y = y + noise * rng.standard_normal(y.size)
    return np.round(y / quantum) * quantum if quantum else y


# the default link's first two closed-loop modes (sampled loop) as the tip sees them after a slew,
# with the rigid-body decay of the sliding-mode loop and a small offset
DEFAULT_LINK = [(31.073, 5.42e-4, 0.03, 0.4), (194.54, 8.5e-5, 2e-3, -1.0)]
RIGID = [(5.78, 4e-3), (7.30, -3e-3)]
# two modes 1.2 rad/s apart: closer than the 2 pi / 4 s = 1.57 rad/s resolution of a 4 s FFT
CLOSE = [(31.0, 1e-3, 0.010, 0.0), (32.2, 2e-3, 0.008, 1.3)]


def check(ident, truth, wn_tol=0.005, zeta_tol=0.20):
    assert len(ident.modes) == len(truth), ident.modes
    for m, (wn, zeta, a, _) in zip(ident.modes, truth):
        assert m.wn == pytest.approx(wn, rel=wn_tol)
        assert m.zeta == pytest.approx(zeta, rel=zeta_tol)


@pytest.mark.slow
def test_noise_free_record_is_exact():
    t = np.arange(0, 4.0, 1e-3)
    y = record(DEFAULT_LINK, t, RIGID, offset=1e-3)
    ident = identify_free_response(t, y, bootstrap=0)
    check(ident, DEFAULT_LINK, wn_tol=1e-9, zeta_tol=1e-6)
    assert ident.decimation > 1 and ident.t0 > 0       # the FIR's half length is trimmed off the start
    for m, (wn, zeta, a, ph) in zip(ident.modes, DEFAULT_LINK):
        # amplitude and phase at the window's start, corrected for the decimation filter's gain
        assert m.amplitude == pytest.approx(a * math.exp(-zeta * wn * ident.t0), rel=1e-6)
        wd = wn * math.sqrt(1 - zeta ** 2)
        assert math.remainder(m.phase - ph - wd * ident.t0, 2 * math.pi) == pytest.approx(0, abs=1e-6)
    # the modal part alone is the record less its real poles and offset
    np.testing.assert_allclose(modal_response(ident, t), record(DEFAULT_LINK, t), atol=1e-8)


@pytest.mark.parametrize("seed", [1, 2])
@pytest.mark.parametrize("noise, quantum", [(3e-4, 0.0), (0.0, 1e-4), (3e-4, 1e-4)],
                         ids=["noise", "quantised", "noise+quantised"])
@pytest.mark.slow
def test_default_link_with_noise_and_quantisation(seed, noise, quantum):
    """3e-4 m rms noise (1 % of the first mode), 0.1 mm quantisation: both modes within 0.5 % / 20 %."""
    rng = np.random.default_rng(seed)
    t = np.arange(0, 4.0, 1e-3)
    y = measured(record(DEFAULT_LINK, t, RIGID), rng, noise, quantum)
    check(identify_free_response(t, y, bootstrap=8), DEFAULT_LINK)


@pytest.mark.parametrize("seed", [1])
@pytest.mark.parametrize("noise, quantum", [(0.0, 0.0), (2e-4, 0.0), (2e-4, 5e-5)],
                         ids=["clean", "noise", "noise+quantised"])
@pytest.mark.slow
def test_two_modes_closer_than_the_fourier_resolution(seed, noise, quantum):
    rng = np.random.default_rng(seed)
    t = np.arange(0, 4.0, 1e-3)
    y = measured(record(CLOSE, t, RIGID), rng, noise, quantum)
    fft_resolution = 2 * math.pi / (t[-1] - t[0])
    assert CLOSE[1][0] - CLOSE[0][0] < fft_resolution
    check(identify_free_response(t, y, bootstrap=8), CLOSE)


@pytest.mark.slow
def test_uncertainty_matches_the_scatter_over_noise_realisations():
    """wn_std and zeta_std are one sigma: over 10 noise draws the scatter of the estimates agrees with
    the mean reported std within a factor 2, and the truth is within 3 sigma in at least 9 of 10.
    (Offline, with 40 draws and 30 replicas: scatter / reported = 0.89 and 0.85 with white noise,
    1.12 and 1.09 with noise and quantisation.)"""
    t = np.arange(0, 1.5, 2e-3)
    truth = [(31.0, 2e-3, 0.01, 0.3)]
    clean = record(truth, t, RIGID)
    est, std, inside = [], [], 0
    for seed in range(10):
        ident = identify_free_response(t, measured(clean, np.random.default_rng(100 + seed), 1e-3), bootstrap=12,
                                       seed=seed)
        m = ident.modes[0]
        est.append((m.wn, m.zeta))
        std.append((m.wn_std, m.zeta_std))
        inside += abs(m.wn - 31.0) <= 3 * m.wn_std and abs(m.zeta - 2e-3) <= 3 * m.zeta_std
    spread = np.std(np.array(est), axis=0, ddof=1)
    reported = np.mean(np.array(std), axis=0)
    for s, r in zip(spread, reported):
        assert 0.5 <= s / r <= 2.0, (spread, reported)
    assert inside >= 9


@pytest.mark.slow
def test_same_record_same_numbers():
    t = np.arange(0, 2.0, 1e-3)
    y = measured(record(DEFAULT_LINK, t), np.random.default_rng(0), 2e-4)
    a = identify_free_response(t, y, bootstrap=5)
    b = identify_free_response(t, y, bootstrap=5)
    assert [(m.wn, m.zeta, m.wn_std, m.zeta_std) for m in a.modes] == \
        [(m.wn, m.zeta, m.wn_std, m.zeta_std) for m in b.modes]


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(3))
def test_coloured_noise_gives_no_mode(seed):
    """Never a mode (let alone a shaper) built on noise: low-passed white noise passes the quietness
    check (it is smooth) and a pencil fits resonances to it, which the two halves do not confirm."""
    from scipy.signal import butter, lfilter

    t = np.arange(0, 3.0, 1e-3)
    b, a = butter(2, [5, 20, 60][seed % 3] / 500)
    y = lfilter(b, a, np.random.default_rng(seed).standard_normal(t.size))
    with pytest.raises(NoModeError):
        identify_free_response(t, y, bootstrap=4)


def test_white_noise_is_too_quiet():
    t = np.arange(0, 3.0, 1e-3)
    rng = np.random.default_rng(7)
    with pytest.raises(TooQuietError, match="too quiet"):
        identify_free_response(t, 1e-3 * rng.standard_normal(t.size))
    with pytest.raises(TooQuietError):
        identify_free_response(t, measured(np.zeros_like(t), rng, 1e-4, 1e-4))


def test_too_quiet_and_constant_records():
    t = np.arange(0, 3.0, 1e-3)
    with pytest.raises(TooQuietError, match="constant"):
        identify_free_response(t, np.zeros_like(t))
    rng = np.random.default_rng(3)
    y = measured(record([(31.0, 1e-3, 2e-5, 0.0)], t), rng, 1e-3)   # the mode 50x below the noise
    with pytest.raises(TooQuietError, match="too quiet"):
        identify_free_response(t, y)


def test_too_short_records():
    t = np.arange(0, 0.05, 1e-3)
    with pytest.raises(TooShortError, match="at least"):
        identify_free_response(t, record([(31.0, 1e-3, 0.01, 0.0)], t))
    t = np.arange(0, 0.15, 1e-3)       # 150 samples: 0.74 of a 31 rad/s cycle
    with pytest.raises(TooShortError, match="cycle"):
        identify_free_response(t, record([(31.0, 1e-3, 0.01, 0.0)], t))


def test_bad_time_bases():
    t = np.arange(0, 1.0, 1e-3)
    y = record([(31.0, 1e-3, 0.01, 0.0)], t)
    t2 = t.copy()
    t2[100] += 3e-4
    with pytest.raises(IdentificationError, match="uniformly"):
        identify_free_response(t2, y)
    y2 = y.copy()
    y2[5] = np.nan
    with pytest.raises(IdentificationError, match="non-finite"):
        identify_free_response(t, y2)


def test_free_response_start():
    t = np.arange(10) * 0.1
    assert free_response_start(t, np.ones(10)) == 0.0
    r = np.array([0, 1, 1, 2, 2, 2, 2, 2, 2, 2], dtype=float)
    assert free_response_start(t, r) == pytest.approx(0.3)
    r[-1] = 3
    assert free_response_start(t, r) is None
