"""Modes (frequency, damping, amplitude) of a free response, by the matrix pencil method (pure numpy).

    ident = identify_free_response(t, y)
    for m in ident.modes: m.wn, m.zeta, m.wn_std, m.zeta_std, m.amplitude

Model. After its input stops changing, a linear loop's output is a sum of damped exponentials,
y_k = sum_i R_i z_i^k (+ noise), z_i = exp(s_i dt): complex pairs are the oscillatory modes, real poles
the rigid-body decay and any constant offset (z = 1). Unlike an FFT peak, whose resolution is 2 pi / T_window,
a subspace fit resolves two lightly damped modes closer than that and reads the damping from the decay.

Method (Hua and Sarkar's SVD-truncated matrix pencil, which for one output is the eigensystem
realisation algorithm on the free response):

1. Checks: finite, uniformly sampled, at least MIN_SAMPLES points; "too quiet" when the signal's spread
   about its mean is below QUIET_RATIO times the sample-to-sample noise (second differences, which see
   white noise and quantisation but hardly a mode far below the sampling rate).
2. Decimation to at most TARGET_SAMPLES points: a linear-phase FIR low-pass (cutoff 0.8 of the new
   Nyquist frequency), kept only where it is fully inside the data ('valid'), then every q-th sample.
   A filtered sum of exponentials is the same sum with amplitudes R_i H(z_i): the poles are untouched
   and the amplitudes are divided back by H(z_i). Modes above the pass band (``band`` in the result)
   are not identified. A record longer than TARGET_SAMPLES at the rate its content needs is cut to its
   first TARGET_SAMPLES decimated samples (where the free response is largest).
3. Hankel matrix of the decimated record, L = N/3 columns (the pencil parameter Hua and Sarkar recommend
   for noise), SVD. Model order M: the singular values above ORDER_FLOOR times the median of the tail
   (the noise floor; singular values of pure noise spread only a factor ~2 about it) and above
   RELATIVE_FLOOR of the largest, at most MAX_ORDER. Over-estimating M is harmless (extra poles fit noise
   and are rejected in step 5); under-estimating merges modes, so the floor is set low.
4. Poles: eigenvalues of pinv(V1) V2 from the shifted right singular vectors; residues by least squares
   on the Vandermonde matrix; s = log(z) / dt, wn = |s|, zeta = -Re(s) / |s|.
5. A pole pair is a mode when it oscillates (at least MIN_CYCLES damped cycles in the window), lies in
   the pass band, stands out of the noise: SNR = sqrt(energy of its term) / (residual rms) >= MIN_SNR
   (20: a steady sinusoid of amplitude 0.6 sigma over 2000 samples), and is a free response: each half
   of the window, identified on its own, has a pole within SEGMENT_MATCH (1 %) of it. A free response
   is deterministic, so both halves show its modes; the resonances a pencil fits to coloured noise land
   at other frequencies in each half. Trial (low-passed white noise, 120 records of 3 and 5 s): the
   half test alone let 9 through, all with SNR below 16; with both tests none. So a noise record
   yields no mode: never a shaper built on noise. The price: two modes must be resolvable in half the
   window (about 2 s for modes 4 % apart at 31 rad/s), and a mode that has died out in the second half
   is dropped (a note says so).
6. Uncertainty: a moving-block bootstrap of the residual. BOOTSTRAP replicas fitted response +
   resampled residual blocks (block length N^(1/3), which keeps short-range correlation such as the
   quantisation's) are identified again with the same L and M (the top singular subspace by a few
   subspace iterations from the original one, see _refit); each mode is matched to the nearest pole
   of each replica. ``wn_std`` and ``zeta_std`` are the standard deviations over the replicas: the scatter
   the noise in this record causes in the estimate (one sigma; over 40 noise draws the scatter of the
   estimates was 0.85 to 1.12 times the mean reported std, see tests/test_modal_id.py). They do not include a bias from a
   model the data does not follow (a nonlinearity, a window that still holds forced response). A mode
   found in fewer than MIN_FOUND of the replicas is noise-like and dropped. The random generator is
   seeded, so the same record always gives the same numbers.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

MIN_SAMPLES = 64
TARGET_SAMPLES = 2000
QUIET_RATIO = 3.0
ORDER_FLOOR = 4.0
RELATIVE_FLOOR = 1e-9
MAX_ORDER = 40
MIN_CYCLES = 2.0
SEGMENT_MATCH = 0.01
SEGMENT_FRACTION = 0.5
MIN_SNR = 20.0
BOOTSTRAP = 30
MIN_FOUND = 0.8
REFIT_ITERATIONS = 6
NOTE_ZETA = 0.1        # dropped poles more damped than this are not worth a note
FIR_TAPS_PER_FACTOR = 20
PASS_FRACTION = 0.8     # FIR cutoff, fraction of the decimated Nyquist frequency
BAND_FRACTION = 0.75    # modes are reported up to this fraction of the decimated Nyquist frequency


class IdentificationError(ValueError):
    """The record cannot give a mode estimate; the one-line message says what was found."""


class TooShortError(IdentificationError):
    pass


class TooQuietError(IdentificationError):
    pass


class NoModeError(IdentificationError):
    pass


@dataclass(frozen=True)
class IdentifiedMode:
    wn: float             # rad/s, undamped natural frequency |s|
    zeta: float           # -Re(s) / |s| (negative: the oscillation grows)
    wn_std: float         # one-sigma bootstrap scatter (rad/s)
    zeta_std: float
    amplitude: float      # of the oscillation at the window's start, in the signal's unit
    phase: float          # rad, y = amplitude exp(-zeta wn t') cos(wd t' + phase), t' from the window start
    snr: float            # sqrt(energy of the mode's term) / residual rms
    found: float          # fraction of bootstrap replicas in which the mode was found

    @property
    def wd(self) -> float:
        return self.wn * math.sqrt(max(0.0, 1.0 - self.zeta * self.zeta))


@dataclass
class Identification:
    modes: list[IdentifiedMode]           # significant oscillatory modes, by frequency
    order: int                            # model order M (number of poles, real and complex)
    singular_values: np.ndarray           # of the Hankel matrix, for the order plot
    t0: float                             # window start (s)
    t1: float                             # window end (s)
    dt: float                             # decimated sample time (s)
    decimation: int
    band: float                           # highest frequency identified (rad/s)
    noise_std: float                      # residual rms at the decimated rate
    times: np.ndarray = field(repr=False, default=None)     # decimated samples and the fit
    data: np.ndarray = field(repr=False, default=None)
    fit: np.ndarray = field(repr=False, default=None)
    poles: np.ndarray = field(repr=False, default=None)     # every pole s (1/s)
    notes: list[str] = field(default_factory=list)


# ------------------------------------------------------------------------------------------ helpers

def _uniform_step(t: np.ndarray) -> float:
    d = np.diff(t)
    if np.any(d <= 0):
        raise IdentificationError("time is not strictly increasing")
    dt = float(np.median(d))
    if np.max(np.abs(d - dt)) > 1e-6 * dt:
        raise IdentificationError(f"not uniformly sampled (steps from {d.min():.6g} to {d.max():.6g} s)")
    return dt


def noise_level(y: np.ndarray) -> float:
    """White-noise rms from second differences (var(d2 y) = 6 sigma^2 for white noise)."""
    d2 = np.diff(y, 2)
    return float(np.sqrt(np.mean(d2 * d2) / 6.0)) if d2.size else 0.0


def _lowpass(q: int) -> np.ndarray:
    """Linear-phase FIR low-pass for decimation by q: Hamming-windowed sinc, cutoff PASS_FRACTION of the
    decimated Nyquist frequency, unit gain at DC (scipy.signal.firwin's design, written out to spare
    the import of scipy.signal)."""
    taps = FIR_TAPS_PER_FACTOR * q + 1
    fc = PASS_FRACTION / q                         # fraction of the original Nyquist frequency
    m = np.arange(taps) - (taps - 1) / 2
    b = fc * np.sinc(fc * m) * np.hamming(taps)
    return b / b.sum()


def _decimate(y: np.ndarray, q: int):
    """(decimated samples, index offset of the first one in y, the FIR taps) with the FIR fully inside."""
    if q == 1:
        return y.copy(), 0, np.array([1.0])
    b = _lowpass(q)
    filtered = np.convolve(y, b, mode="valid")      # sample j is centred on y[j + (taps - 1) / 2]
    return filtered[::q], (b.size - 1) // 2, b


def _fir_gain(b: np.ndarray, z: np.ndarray, q: int) -> np.ndarray:
    """H at the full-rate pole z_full = z^(1/q) of a centred FIR: sum_m b_m z_full^(c - m)."""
    if b.size == 1:
        return np.ones_like(z)
    c = (b.size - 1) // 2
    zf = np.exp(np.log(z.astype(complex)) / q)
    m = np.arange(b.size)
    return np.array([np.sum(b * zi ** (c - m)) for zi in zf])


def _psd(y: np.ndarray, dt: float, seg: int) -> tuple[np.ndarray, np.ndarray]:
    """Averaged Hann-windowed periodogram over half-overlapping segments (Welch), one-sided."""
    w = np.hanning(seg)
    starts = range(0, y.size - seg + 1, max(1, seg // 2))
    p = np.mean([np.abs(np.fft.rfft(w * y[s:s + seg])) ** 2 for s in starts], axis=0)
    return np.fft.rfftfreq(seg, dt), p


def _band_decimation(y: np.ndarray, dt: float) -> int:
    """The largest decimation factor that keeps the record's content (PSD within 60 dB of its peak and
    above its noise floor) at or below 0.4 of the decimated Nyquist frequency."""
    n = y.size
    f, p = _psd(y - y.mean(), dt, min(n, 1024))
    if p.size < 4 or not np.any(p > 0):
        return 1
    floor = np.median(p[p.size // 2:])
    strong = np.nonzero((p > 1e-6 * p.max()) & (p > 100 * floor))[0]
    if strong.size == 0:
        return 1
    f_top = max(f[strong[-1]], f[1])
    return max(1, int(math.floor((1.0 / dt) / (2.0 * f_top / 0.4))))


def _hankel(y: np.ndarray, L: int) -> np.ndarray:
    from numpy.lib.stride_tricks import sliding_window_view

    return sliding_window_view(y, L + 1)          # (N - L) x (L + 1), row k = y[k:k+L+1]


def _order(s: np.ndarray, max_order: int) -> int:
    tail = s[min(2 * max_order, s.size // 2):]
    floor = float(np.median(tail)) if tail.size else 0.0
    thr = max(ORDER_FLOOR * floor, RELATIVE_FLOOR * s[0])
    return int(max(1, min(max_order, np.count_nonzero(s > thr))))


def _pencil_poles(Vh: np.ndarray, M: int) -> np.ndarray:
    V = Vh[:M].conj().T                            # (L + 1) x M right singular vectors
    V1, V2 = V[:-1], V[1:]
    return np.linalg.eigvals(np.linalg.lstsq(V1, V2, rcond=None)[0])


def _residues(y: np.ndarray, z: np.ndarray):
    """Least-squares residues of y_k = sum R_i z_i^k, and the fit. Growing poles are referred to the
    last sample (z^(k - N + 1)) so the Vandermonde matrix does not overflow."""
    N = y.size
    k = np.arange(N)[:, None]
    ref = np.where(np.abs(z) > 1.0, N - 1, 0)
    with np.errstate(over="ignore", under="ignore", invalid="ignore"):
        Z = np.exp((k - ref[None, :]) * np.log(z.astype(complex))[None, :])
    Z[~np.isfinite(Z)] = 0.0
    R = np.linalg.lstsq(Z, y.astype(complex), rcond=None)[0]
    fit = (Z @ R).real
    with np.errstate(over="ignore", invalid="ignore"):
        R0 = R * np.exp(-ref * np.log(z.astype(complex)))   # residue at k = 0
    return R0, fit, Z, R


def _segments(n: int) -> list[tuple[int, int]]:
    """The first and the last SEGMENT_FRACTION of n samples."""
    m = int(round(SEGMENT_FRACTION * n))
    return [(0, m), (n - m, n)]


def _fit(y: np.ndarray, L: int, max_order: int):
    """Poles of the full fit: SVD of the Hankel matrix (exact also for noise-free records), the singular
    values, the order and the kept right singular vectors ((L+1) x M)."""
    H = _hankel(y, L)
    _, s, Vh = np.linalg.svd(H, full_matrices=False)
    M = _order(s, max_order)
    return _pencil_poles(Vh, M), s, M, Vh[:M].T


def _refit(y: np.ndarray, L: int, V0: np.ndarray) -> np.ndarray:
    """Poles of a bootstrap replica, with the order fixed: the top right singular subspace of its Hankel
    matrix by subspace iteration started from the original fit's (V0, (L+1) x M). The replica's matrix
    differs from the original by noise, and the order puts a gap of at least ORDER_FLOOR / 2 between
    the last kept singular value and the noise, so each iteration shrinks the error by (1/2)^2 at worst:
    REFIT_ITERATIONS make it negligible, at a small fraction of the cost of an SVD."""
    H = _hankel(y, L)
    V = V0
    for _ in range(REFIT_ITERATIONS):
        V, _ = np.linalg.qr(H.T @ (H @ V))
    return _pencil_poles(V.T, V.shape[1])


def _oscillatory(z: np.ndarray, dt: float) -> np.ndarray:
    """Indices of the Im(z) > 0 members of complex poles (one per conjugate pair)."""
    return np.nonzero((z.imag > 1e-9 * np.abs(z)) & (np.abs(z) > 0))[0]


def _s(z, dt):
    return np.log(np.asarray(z, dtype=complex)) / dt


# ------------------------------------------------------------------------------------------ the method

def identify_free_response(t, y, *, max_order: int = MAX_ORDER, bootstrap: int = BOOTSTRAP,
                           seed: int = 0, min_snr: float = MIN_SNR) -> Identification:
    """Modes of the free response y(t) (see the module docstring); IdentificationError if there are none."""
    t = np.asarray(t, dtype=float).reshape(-1)
    y = np.asarray(y, dtype=float).reshape(-1)
    if t.size != y.size:
        raise IdentificationError(f"{t.size} times but {y.size} values")
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(y))):
        raise IdentificationError("the record holds non-finite values")
    span = f"t = {t[0]:.6g} .. {t[-1]:.6g} s" if t.size else "an empty window"
    if t.size < MIN_SAMPLES:
        raise TooShortError(f"{span} holds {t.size} samples, at least {MIN_SAMPLES} are needed")
    dt = _uniform_step(t)
    notes: list[str] = []

    spread = float(np.std(y))
    noise = noise_level(y)
    if spread == 0.0:
        raise TooQuietError(f"the signal is constant ({y[0]:.6g}) over {span}: nothing to identify")
    if spread < QUIET_RATIO * noise:
        raise TooQuietError(f"the signal is too quiet over {span}: rms {spread:.3g} about its mean against "
                            f"sample-to-sample noise {noise:.3g} (need {QUIET_RATIO:g}x)")

    # decimation
    q_len = max(1, int(math.ceil(t.size / TARGET_SAMPLES)))
    q_band = _band_decimation(y, dt)
    q = min(q_len, q_band)
    if q < q_len:
        keep = TARGET_SAMPLES * q + FIR_TAPS_PER_FACTOR * q + 1
        notes.append(f"the record's content reaches {math.pi / (q * dt) * 0.4:.4g} rad/s: using its first "
                     f"{keep * dt:.4g} s at {1 / (q * dt):.4g} Hz")
        t, y = t[:keep], y[:keep]
    yd, offset, b = _decimate(y, q)
    td = t[offset::q][: yd.size]
    dtd = q * dt
    N = yd.size
    if N < MIN_SAMPLES:
        raise TooShortError(f"{span} holds {N} samples after decimation by {q}, at least {MIN_SAMPLES} are needed")
    band = BAND_FRACTION * math.pi / dtd if q > 1 else math.pi / dtd
    L = N // 3
    max_order = int(min(max_order, L - 1))

    z, sv, M, V0 = _fit(yd, L, max_order)
    R0, fit, _, _ = _residues(yd, z)
    resid = yd - fit
    dof = max(1, N - 2 * M)
    sigma = float(np.sqrt(np.sum(resid ** 2) / dof))
    gain = _fir_gain(b, z, q)

    window = td[-1] - td[0]
    candidates, brief = [], []
    for i in _oscillatory(z, dtd):
        si = _s(z[i], dtd)
        if si.imag > band:
            continue
        mag = np.abs(z[i]) ** np.arange(N)
        energy = float(np.sum((2 * abs(R0[i]) * mag) ** 2) / 2.0)
        snr = math.sqrt(energy) / sigma if sigma > 0 else math.inf
        if snr < min_snr:
            continue
        if si.imag * window < 2 * math.pi * MIN_CYCLES:
            brief.append(si)
            continue
        amp = 2 * abs(R0[i] / gain[i])
        phase = float(np.angle(R0[i] / gain[i]))
        candidates.append((i, si, amp, phase, snr))
    if not candidates and brief:
        slow = min(brief, key=lambda s: s.imag)
        raise TooShortError(f"{span} ({window:.3g} s) holds {slow.imag * window / (2 * math.pi):.2g} cycles of "
                            f"the {abs(slow):.4g} rad/s oscillation it shows; at least {MIN_CYCLES:g} are needed")
    if not candidates:
        raise NoModeError(_no_mode_message(z, dtd, span, band, sigma, M))

    # a free response is deterministic: each part of the window, identified on its own, shows the mode
    # again; a resonance fitted to coloured noise lands elsewhere in each part
    confirmed = []
    parts = [yd[a:b] for a, b in _segments(N)]
    part_poles = [_fit(p, p.size // 3, min(max_order, p.size // 3 - 1))[0] for p in parts]
    for c in candidates:
        seen = [_s(zp[_oscillatory(zp, dtd)], dtd) for zp in part_poles]
        gaps = [float(np.min(np.abs(sp - c[1]))) / abs(c[1]) if sp.size else math.inf for sp in seen]
        if max(gaps) <= SEGMENT_MATCH:
            confirmed.append(c)
        elif -c[1].real / abs(c[1]) <= NOTE_ZETA:         # heavily damped noise poles go unmentioned
            left = math.exp(c[1].real * window)
            hint = (f"; it has decayed to {left:.1%} by the window's end, a shorter window (--to) may keep it"
                    if left < 0.1 else "")
            notes.append(f"dropped a pole at {abs(c[1]):.4g} rad/s (zeta {-c[1].real / abs(c[1]):.2g}): one half "
                         f"of the window shows nothing within {SEGMENT_MATCH:.0%} of it, so it is not a free "
                         f"response{hint}")
    if not confirmed:
        fitted = sorted(abs(c[1]) for c in candidates)
        listed = ", ".join(f"{w:.4g}" for w in fitted[:4]) + (", ..." if len(fitted) > 4 else "")
        raise NoModeError(f"no mode over {span} is the same in both halves of the window: the oscillations "
                          f"fitted ({listed} rad/s) are not a free response (noise, or the loop still forced)")
    candidates = confirmed

    # bootstrap of the residual
    rng = np.random.default_rng(seed)
    blk = max(1, int(round(N ** (1.0 / 3.0))))
    s_c = np.array([c[1] for c in candidates])
    draws = np.full((bootstrap, len(candidates)), np.nan + 0j)
    for r in range(bootstrap):
        starts = rng.integers(0, N - blk + 1, size=int(math.ceil(N / blk)))
        e = np.concatenate([resid[a:a + blk] for a in starts])[:N]
        zr = _refit(fit + e, L, V0)
        sr = _s(zr[_oscillatory(zr, dtd)], dtd)
        if sr.size == 0:
            continue
        draws[r] = _match(s_c, sr)
    modes = []
    for j, (i, si, amp, phase, snr) in enumerate(candidates):
        got = draws[:, j]
        got = got[np.isfinite(got)]
        found = got.size / bootstrap if bootstrap else 1.0
        if bootstrap and found < MIN_FOUND:
            if -si.real / abs(si) <= NOTE_ZETA:
                notes.append(f"dropped a pole at {abs(si):.4g} rad/s: found in only {found:.0%} of the "
                             f"bootstrap replicas")
            continue
        wn_r, zeta_r = np.abs(got), -got.real / np.abs(got)
        modes.append(IdentifiedMode(
            wn=float(abs(si)), zeta=float(-si.real / abs(si)),
            wn_std=float(np.std(wn_r, ddof=1)) if got.size > 1 else 0.0,
            zeta_std=float(np.std(zeta_r, ddof=1)) if got.size > 1 else 0.0,
            amplitude=float(amp), phase=phase, snr=float(snr), found=float(found)))
    if not modes:
        raise NoModeError(f"no mode over {span} survives the bootstrap: the poles found are not stable "
                          f"against the record's noise (rms {sigma:.3g})")
    modes.sort(key=lambda m: m.wn)
    return Identification(modes=modes, order=M, singular_values=sv, t0=float(td[0]), t1=float(td[-1]),
                          dt=dtd, decimation=q, band=band, noise_std=sigma, times=td, data=yd, fit=fit,
                          poles=_s(z, dtd), notes=notes)


def _match(targets: np.ndarray, found: np.ndarray) -> np.ndarray:
    """For each target pole the nearest found pole (relative distance), or NaN when it is farther than
    half the distance to the next target (or 5 %): a replica's pole is claimed by one target only."""
    out = np.full(targets.size, np.nan + 0j)
    for j, s in enumerate(targets):
        others = np.delete(targets, j)
        limit = 0.05 * abs(s)
        if others.size:
            limit = min(limit, 0.5 * float(np.min(np.abs(others - s))))
        d = np.abs(found - s)
        k = int(np.argmin(d))
        if d[k] <= limit:
            out[j] = found[k]
    return out


def _no_mode_message(z, dt, span, band, sigma, M) -> str:
    osc = [abs(_s(zi, dt)) for zi in z[_oscillatory(z, dt)]]
    seen = f"; the {M}-pole fit holds only noise-level or too slow oscillations" if osc else \
        f"; the {M}-pole fit has no oscillatory pole"
    return (f"no oscillation stands out of the noise over {span} (below {band:.4g} rad/s, SNR >= {MIN_SNR:g} "
            f"against residual rms {sigma:.3g}){seen}")


def free_response_start(t, reference) -> float | None:
    """The first time after which `reference` (the loop's input) no longer changes: where its free
    response starts. None if it changes at the last sample (no free response in the record)."""
    t = np.asarray(t, dtype=float)
    r = np.asarray(reference, dtype=float)
    changed = np.nonzero(r[1:] != r[:-1])[0]
    if changed.size == 0:
        return float(t[0])
    k = int(changed[-1]) + 1                # r[k] is the last new value
    return None if k >= t.size - 1 else float(t[k])


def modal_response(ident: Identification, t) -> np.ndarray:
    """The identified oscillatory modes alone at times t (amplitude, phase, decay from the window start)."""
    t = np.asarray(t, dtype=float) - ident.t0
    y = np.zeros_like(t)
    for m in ident.modes:
        y += m.amplitude * np.exp(-m.zeta * m.wn * t) * np.cos(m.wd * t + m.phase)
    return y


__all__ = ["IdentificationError", "TooShortError", "TooQuietError", "NoModeError", "IdentifiedMode",
           "Identification", "identify_free_response", "noise_level", "free_response_start", "modal_response"]
