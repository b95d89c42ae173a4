"""The oscillation detector: the sustained periodic component of a signal over a window.

A limit cycle is what a pilot sees as the aircraft hunting: a periodic component that repeats
(:data:`MIN_CYCLES` cycles or more in the window), does not decay (:data:`MIN_PERSISTENCE`) and is
what the signal does rather than noise (:data:`MIN_EXPLAINED` of the detrended variance). The
periodogram finds the fundamental, a compiled refinement and a least-squares fit of
:data:`HARMONICS` harmonics measure it; :func:`detect_oscillations` shares one trend removal and one
FFT among several signals of one window. Used by :func:`harness.judge.metrics.run_metrics`.
"""
from __future__ import annotations

import functools
import math
import threading
from dataclasses import dataclass

import numpy as np

from aircraft_models.jit import kernel

__all__ = ["Oscillation", "detect_oscillation", "detect_oscillations", "MIN_CYCLES", "MIN_PERSISTENCE",
           "MIN_EXPLAINED", "HARMONICS"]


@dataclass(frozen=True)
class Oscillation:
    """What :func:`detect_oscillation` found in one signal over a window."""

    pp: float            # peak to peak of the signal itself (noise included)
    rms: float           # RMS about its mean
    periodic_pp: float   # peak to peak of the fitted periodic component (fundamental + harmonics)
    period_s: float      # of that component
    crossings: int       # mean crossings with hysteresis of a quarter of periodic_pp
    persistence: float   # periodic amplitude in the window's second half over its first half
    explained: float     # fraction of the detrended signal's variance the periodic component explains
    sustained: bool      # a limit cycle: repeated crossings, not decaying, periodic rather than noise

    @property
    def limit_cycle_pp(self) -> float:
        """Peak to peak of the sustained periodic component; 0 when there is none."""
        return self.periodic_pp if self.sustained else 0.0


#: detector settings: at least two full cycles in the window; a component decaying faster than
#: to 70 % over half the window (a damping ratio above about 0.06 at a 5 s period) is a transient,
#: not a limit cycle; below half the detrended variance it is not what the signal does (noise,
#: turbulence response spread over many frequencies); seven harmonics rebuild a triangle wave's peak
#: to 95 % and a square wave's to within its Gibbs overshoot
MIN_CYCLES, MIN_PERSISTENCE, MIN_EXPLAINED, HARMONICS = 2, 0.7, 0.5, 7
#: frequencies tried within one periodogram bin of the peak
REFINE_POINTS = 41
#: samples between exact evaluations of cos and sin in the compiled fits: between them a phasor is rotated
#: by one sample's angle (uniform sampling), which drifts by about 1e-16 a sample
ANCHOR = 128
#: sampling this close to uniform (largest deviation from t0 + i h, in steps h) is rotated, other
#: sampling evaluated exactly at every sample (slower): the phase error is then below 2e-10 rad at the
#: seventh harmonic of 5 Hz, and for t = k dt in floating point about 1e-12 rad (rounding of t)
UNIFORM = 1e-10


@kernel
def _refine_kernel(tt, r, lo, hi, points, stride):
    """The frequency of ``lo, ..., hi`` (``points`` equally spaced, as np.linspace spaces them) whose
    Fourier sum ``|sum_i r_i exp(-2 pi j f tt_i)|`` over the detrended signal is largest."""
    n = len(tt)
    step = (hi - lo) / (points - 1)
    g = np.empty(points)
    for j in range(points):
        g[j] = j * step + lo
    g[points - 1] = hi
    h = (tt[n - 1] - tt[0]) / (n - 1)
    two_pi = 2.0 * math.pi
    ec, es = np.cos(two_pi * g * h), np.sin(two_pi * g * h)  # per-sample rotation of each frequency
    pc, ps = np.empty(points), np.empty(points)
    sc, ss = np.zeros(points), np.zeros(points)
    due = 0  # samples to the next exact evaluation (i % stride, without a division a sample)
    for i in range(n):
        ri = r[i]
        if due == 0:
            ti = tt[i]
            for j in range(points):
                a = two_pi * (g[j] * ti)
                c, s = math.cos(a), math.sin(a)
                pc[j], ps[j] = c, s
                sc[j] += ri * c
                ss[j] += ri * s
            due = stride
        else:
            for j in range(points):  # the phasor rotated and summed in one pass
                c = pc[j] * ec[j] - ps[j] * es[j]
                s = ps[j] * ec[j] + pc[j] * es[j]
                pc[j], ps[j] = c, s
                sc[j] += ri * c
                ss[j] += ri * s
        due -= 1
    best, f = -1.0, lo
    for j in range(points):
        m = math.hypot(sc[j], ss[j])
        if m > best:
            best, f = m, g[j]
    return f


@kernel
def _design_kernel(x, f, harmonics, stride, A):
    """Fill ``A`` (by columns: ``A[k]`` is column k) with the design matrix of :func:`detect_oscillation`'s
    fit: 1, x, x^2, then cos and sin of ``2 pi k f x`` for k = 1..harmonics (the harmonics by angle
    addition from the first; the first exact every ``stride`` samples and rotated by one sample between)."""
    n = len(x)
    w = 2.0 * math.pi * f
    h = (x[n - 1] - x[0]) / (n - 1)
    ec, es = math.cos(w * h), math.sin(w * h)
    c1 = s1 = 0.0
    due = 0  # samples to the next exact evaluation
    for i in range(n):
        if due == 0:
            c1, s1 = math.cos(w * x[i]), math.sin(w * x[i])
            due = stride
        else:
            c1, s1 = c1 * ec - s1 * es, s1 * ec + c1 * es
        due -= 1
        xi = x[i]
        A[0, i], A[1, i], A[2, i] = 1.0, xi, xi * xi
        c, s = c1, s1
        for k in range(harmonics):
            A[3 + 2 * k, i], A[4 + 2 * k, i] = c, s
            c, s = c * c1 - s * s1, s * c1 + c * s1


@kernel
def _normals_kernel(A, y):
    """The fit's normal equations over the window and its two halves: (G, b), [0] the window's
    ``A^T A``, ``A^T y``, [1] and [2] the halves'. The harmonic products are formed from sums of single
    harmonics up to twice the highest (cos a cos b = (cos(a - b) + cos(a + b)) / 2 and the like): 80
    sums a sample instead of the 289 products (loops, not BLAS: a threaded BLAS on products this small
    costs more in waking its threads than the products)."""
    m, n = A.shape
    H = (m - 3) // 2
    half = n // 2
    G = np.zeros((3, m, m))
    b = np.zeros((3, m))
    for q, i0, i1 in ((1, 0, half), (2, half, n)):
        C = np.zeros(2 * H + 1)  # sums of cos(j theta), sin(j theta), j = 0..2H
        S = np.zeros(2 * H + 1)
        XC = np.zeros((2, H + 1))  # sums of x^p cos(k theta), x^p sin(k theta), p = 1, 2
        XS = np.zeros((2, H + 1))
        YC = np.zeros(H + 1)  # sums of y cos(k theta), y sin(k theta)
        YS = np.zeros(H + 1)
        # one sum per loop, over the samples, several independent sums in each (no serial dependency), each in
        # a register: sums of x^p, p = 0..4, and of y x^p, p = 0..2
        x, x2 = A[1], A[2]
        X0 = X1 = X2 = X3 = X4 = Y0 = Y1 = Y2 = 0.0
        for i in range(i0, i1):
            X0 += 1.0
            X1 += x[i]
            X2 += x2[i]
            X3 += x2[i] * x[i]
            X4 += x2[i] * x2[i]
            Y0 += y[i]
            Y1 += y[i] * x[i]
            Y2 += y[i] * x2[i]
        X, Y = (X0, X1, X2, X3, X4), (Y0, Y1, Y2)
        for k in range(1, H + 1):
            ck, sk = A[1 + 2 * k], A[2 + 2 * k]
            c0 = s0 = c1 = s1 = c2 = s2 = cy = sy = 0.0
            for i in range(i0, i1):
                c, s = ck[i], sk[i]
                c0 += c
                s0 += s
                c1 += x[i] * c
                s1 += x[i] * s
                c2 += x2[i] * c
                s2 += x2[i] * s
                cy += y[i] * c
                sy += y[i] * s
            C[k], S[k], XC[0, k], XS[0, k], XC[1, k], XS[1, k], YC[k], YS[k] = c0, s0, c1, s1, c2, s2, cy, sy
        hc, hs, fc, fs = A[1 + 2 * H], A[2 + 2 * H], A[3], A[4]
        for i in range(i0, i1):  # harmonics H + 1 .. 2H by angle addition from the H-th
            c, s = hc[i], hs[i]
            c1, s1 = fc[i], fs[i]
            for k in range(H + 1, 2 * H + 1):
                c, s = c * c1 - s * s1, s * c1 + c * s1
                C[k] += c
                S[k] += s
        C[0] = X[0]
        Gq, bq = G[q], b[q]
        for u in range(3):
            bq[u] = Y[u]
            for v in range(3):
                Gq[u, v] = X[u + v]
        for k in range(1, H + 1):
            ck, sk = 1 + 2 * k, 2 + 2 * k
            bq[ck], bq[sk] = YC[k], YS[k]
            Gq[0, ck] = Gq[ck, 0] = C[k]
            Gq[0, sk] = Gq[sk, 0] = S[k]
            for p in range(2):
                Gq[1 + p, ck] = Gq[ck, 1 + p] = XC[p, k]
                Gq[1 + p, sk] = Gq[sk, 1 + p] = XS[p, k]
            for j in range(1, H + 1):
                cj, sj = 1 + 2 * j, 2 + 2 * j
                d = abs(k - j)
                sd = S[d] if k >= j else -S[d]
                Gq[ck, cj] = 0.5 * (C[d] + C[k + j])
                Gq[sk, sj] = 0.5 * (C[d] - C[k + j])
                Gq[sk, cj] = 0.5 * (S[k + j] + sd)  # sin(k t) cos(j t)
                Gq[cj, sk] = Gq[sk, cj]
    G[0] = G[1] + G[2]
    b[0] = b[1] + b[2]
    return G, b


@kernel
def _detrend_kernel(tau, Y):
    """``Y`` (rows) less its least-squares quadratic trend in ``tau`` (projection on the trend columns
    1, tau, tau^2 made orthonormal by modified Gram-Schmidt), and each row's variance after it."""
    k, n = Y.shape
    Q = np.empty((3, n))
    for i in range(n):
        Q[0, i], Q[1, i], Q[2, i] = 1.0, tau[i], tau[i] * tau[i]
    for j in range(3):
        for p in range(j):
            d = 0.0
            for i in range(n):
                d += Q[p, i] * Q[j, i]
            for i in range(n):
                Q[j, i] -= d * Q[p, i]
        d = 0.0
        for i in range(n):
            d += Q[j, i] * Q[j, i]
        d = math.sqrt(d)
        for i in range(n):
            Q[j, i] /= d
    R = Y.copy()
    var = np.empty(k)
    for r in range(k):
        for j in range(3):
            d = 0.0
            for i in range(n):
                d += Q[j, i] * Y[r, i]
            for i in range(n):
                R[r, i] -= d * Q[j, i]
        var[r] = np.var(R[r])
    return R, var


@kernel
def _signal_stats_kernel(Y):
    """Per row: peak to peak, RMS about the mean, all finite (1.0 or 0.0), mean square."""
    k, n = Y.shape
    out = np.empty((k, 4))
    for r in range(k):
        y = Y[r]
        out[r, 0] = y.max() - y.min()
        out[r, 1] = np.std(y)
        finite = 1.0
        sq = 0.0
        for i in range(n):
            if not math.isfinite(y[i]):
                finite = 0.0
            sq += y[i] * y[i]
        out[r, 2] = finite
        out[r, 3] = sq / n
    return out


@kernel
def _cholesky_solve(G, b, out):
    """``G out = b`` for a symmetric positive definite ``G`` (normal equations); False, ``out`` untouched,
    when ``G`` is not numerically positive definite (then :func:`_solve` decides)."""
    m = len(b)
    L = np.zeros((m, m))
    for j in range(m):
        d = G[j, j]
        for k in range(j):
            d -= L[j, k] * L[j, k]
        if not d > 0.0:
            return False
        L[j, j] = math.sqrt(d)
        for i in range(j + 1, m):
            v = G[i, j]
            for k in range(j):
                v -= L[i, k] * L[j, k]
            L[i, j] = v / L[j, j]
    z = np.empty(m)
    for i in range(m):
        v = b[i]
        for k in range(i):
            v -= L[i, k] * z[k]
        z[i] = v / L[i, i]
    for i in range(m - 1, -1, -1):
        v = z[i]
        for k in range(i + 1, m):
            v -= L[k, i] * out[k]
        out[i] = v / L[i, i]
    return True


@kernel
def _components_kernel(A, y, coef):
    """From the fits' coefficients (``coef[0]`` whole window, [1], [2] its halves): the periodic part's
    peak to peak, the variance fraction it explains, the halves' periodic peak to peak and the crossings
    of the detrended signal (:func:`_crossings`, hysteresis a quarter of the peak to peak)."""
    m, n = A.shape
    half = n // 2
    d = np.empty(n)  # the signal less the fitted trend
    p = np.zeros(n)  # the fitted periodic component
    ph = np.zeros(n)  # the same from the fit of the sample's half of the window
    c00, c01, c02 = coef[0, 0], coef[0, 1], coef[0, 2]
    for i in range(n):
        d[i] = y[i] - (A[0, i] * c00 + A[1, i] * c01 + A[2, i] * c02)
    for a in range(3, m):  # column by column: vectorised over the samples
        c0, c1, c2 = coef[0, a], coef[1, a], coef[2, a]
        for i in range(half):
            p[i] += A[a, i] * c0
            ph[i] += A[a, i] * c1
        for i in range(half, n):
            p[i] += A[a, i] * c0
            ph[i] += A[a, i] * c2
    lo1, hi1 = ph[:half].min(), ph[:half].max()
    lo2, hi2 = ph[half:].min(), ph[half:].max()
    periodic_pp = p.max() - p.min()
    mp = p.mean()
    mr = 0.0
    for i in range(n):
        mr += d[i] - p[i]
    mr /= n
    vp = vr = 0.0
    for i in range(n):
        vp += (p[i] - mp) ** 2
        vr += (d[i] - p[i] - mr) ** 2
    vp /= n
    vr /= n
    return periodic_pp, vp / (vp + vr), hi1 - lo1, hi2 - lo2, _crossings(d, 0.25 * periodic_pp)


@kernel
def _oscillations_kernel(tt, x, Y, R, lo, hi, points, harmonics, stride, A):
    """Per row of ``Y`` (detrended ``R``, periodogram interval ``lo[k], hi[k]``): the refined frequency
    (:func:`_refine_kernel`), the fit of the window and its halves and what :func:`_components_kernel`
    reads from it, as the columns (f, periodic_pp, explained, pp first half, pp second half, crossings,
    solved); a row whose normal equations are not positive definite has solved 0 and is left to
    :func:`_solve` (detect_oscillations). ``A``: room for the design matrix, (3 + 2 harmonics, n)."""
    k, n = Y.shape
    m = 3 + 2 * harmonics
    coef = np.empty((3, m))
    out = np.zeros((k, 7))
    for q in range(k):
        f = _refine_kernel(tt, R[q], lo[q], hi[q], points, stride)
        out[q, 0] = f
        _design_kernel(x, f, harmonics, stride, A)
        G, b = _normals_kernel(A, Y[q])
        if not (_cholesky_solve(G[0], b[0], coef[0]) and _cholesky_solve(G[1], b[1], coef[1])
                and _cholesky_solve(G[2], b[2], coef[2])):
            continue
        out[q, 1], out[q, 2], out[q, 3], out[q, 4], out[q, 5] = _components_kernel(A, Y[q], coef)
        out[q, 6] = 1.0
    return out


_work = threading.local()


def _workspace(name: str, shape: tuple[int, ...], dtype: type = float) -> np.ndarray:
    """A scratch array of this thread (zeros when new), kept from one call to the next: the detector's large temporaries
    (the padded FFT, its spectrum, the design matrix, about 0.8 MB) freshly allocated for every run cost
    some 180 page faults, as much as a third of the detector's time after a flight."""
    a = getattr(_work, name, None)
    if a is None or a.shape != shape or a.dtype != dtype:
        a = np.zeros(shape, dtype)
        setattr(_work, name, a)
    return a


@functools.lru_cache(maxsize=16)
def _periodogram_grid(n: int, T: float, max_freq_hz: float) -> tuple[int, np.ndarray, np.ndarray, np.ndarray]:
    """The periodogram's length (8x zero padding), frequencies, band searched (at least MIN_CYCLES in
    the window, at most ``max_freq_hz`` or a quarter of the sampling rate) and Hann window, for ``n``
    samples over ``T`` seconds: the same for every run of a campaign, so kept (read-only)."""
    dt = T / (n - 1)
    nfft = 8 * (1 << math.ceil(math.log2(n)))
    freqs = np.fft.rfftfreq(nfft, dt)
    band = np.nonzero((freqs >= MIN_CYCLES / T) & (freqs <= min(max_freq_hz, 0.25 / dt)))[0]
    window = np.hanning(n)
    for a in (freqs, band, window):
        a.flags.writeable = False
    return nfft, freqs, band, window


@kernel
def _uniform_kernel(t, tolerance):
    n = len(t)
    h = (t[n - 1] - t[0]) / (n - 1)
    for i in range(n):
        if abs(t[i] - (t[0] + h * i)) > tolerance * h:
            return False
    return True


def _uniform(t: np.ndarray) -> bool:
    """Whether ``t`` is uniform within :data:`UNIFORM` of its step."""
    return bool(_uniform_kernel(np.asarray(t, dtype=float), UNIFORM))


def detect_oscillation(t: np.ndarray, y: np.ndarray, max_freq_hz: float = 5.0,
                       harmonics: int = HARMONICS) -> Oscillation:
    """The sustained periodic component of ``y(t)`` (uniformly sampled: see :data:`UNIFORM`).

    A quadratic trend (a slow settling or a phugoid arc) is removed; the dominant frequency
    with at least :data:`MIN_CYCLES` cycles in the window is found from the periodogram and
    refined; the signal is fitted by least squares with the trend and that frequency's first
    ``harmonics`` harmonics (a rate-limited limit cycle is a triangle or square wave, not a sine).
    It is *sustained* when the fitted component crosses its mean repeatedly (with hysteresis of a
    quarter of its peak to peak, so noise alone does not count), keeps its amplitude across the
    window (:data:`MIN_PERSISTENCE`) and explains most of the detrended signal
    (:data:`MIN_EXPLAINED`). White noise of standard deviation sigma over N samples gives a
    fitted component of only about sigma * sqrt(8 * harmonics / N) peak to peak.

    The refinement, the fits and the crossings run compiled (:func:`_oscillations_kernel`); they give
    what the numpy formulation they replaced gave within about 1e-13 of the signal's scale
    (tests/test_judge_fixture.py).
    """
    y = np.asarray(y, dtype=float)
    return detect_oscillations(t, y.reshape(1, -1), max_freq_hz, harmonics)[0]


def detect_oscillations(t: np.ndarray, Y: np.ndarray, max_freq_hz: float = 5.0,
                        harmonics: int = HARMONICS) -> list[Oscillation]:
    """:func:`detect_oscillation` of each row of ``Y`` (signals sampled at the same ``t``): what the
    signals share (the trend's least squares, the window, the FFT) is computed once, the fits compiled."""
    Y = np.asarray(Y, dtype=float)
    t = np.asarray(t, dtype=float)
    k, n = Y.shape
    stats = _signal_stats_kernel(Y) if n else np.full((k, 4), math.nan)
    out = [Oscillation(float(pp), float(rms), 0.0, math.nan, 0, 0.0, 0.0, False) for pp, rms, _, _ in stats]
    if n < 16:
        return out
    rows = np.nonzero(stats[:, 2] == 1.0)[0]
    if not len(rows):
        return out
    T = float(t[-1] - t[0])
    dt = T / (n - 1)
    tau = (t - t[0]) / T - 0.5  # well-conditioned trend columns
    Yr = Y[rows]
    R, var = _detrend_kernel(tau, Yr)
    keep = var > 1e-18 * np.maximum(1.0, stats[rows, 3])
    rows, Yr, R = rows[keep], Yr[keep], R[keep]
    if not len(rows):
        return out
    nfft, freqs, band, window = _periodogram_grid(n, T, float(max_freq_hz))
    if not len(band):
        return out
    padded = _workspace("padded", (len(rows), nfft))
    if getattr(_work, "padded_n", None) != (n, id(padded)):  # zeros beyond n, written once per buffer and n
        padded[:, n:] = 0.0
        _work.padded_n = (n, id(padded))
    np.multiply(R, window, out=padded[:, :n])
    spectrum = np.fft.rfft(padded, axis=1, out=_workspace("spectrum", (len(rows), nfft // 2 + 1), complex))
    spec = np.abs(spectrum[:, band[0]:band[-1] + 1])
    f0 = freqs[band[0] + np.argmax(spec, axis=1)]
    df = 1.0 / (n * dt)
    stride = ANCHOR if _uniform(t) else 1
    # refine within one periodogram bin: the frequency whose Fourier sum over the detrended signal is largest
    x = tau * T
    res = _oscillations_kernel(t - t[0], x, Yr, R, np.maximum(f0 - df, MIN_CYCLES / T), f0 + df,
                               REFINE_POINTS, harmonics, stride, _workspace("design", (3 + 2 * harmonics, n)))
    for i, y, (f, periodic_pp, explained, pp1, pp2, crossings, solved) in zip(rows, Yr, res):
        if not solved:  # singular or nearly so: LAPACK, then the SVD (rare)
            A = np.empty((3 + 2 * harmonics, n))
            _design_kernel(x, f, harmonics, stride, A)
            G, b = _normals_kernel(A, y)
            periodic_pp, explained, pp1, pp2, crossings = _components_kernel(A, y, _solve(G, b, A, y))
        persistence = pp2 / pp1 if pp1 > 0 else 0.0
        sustained = (crossings >= 2 * MIN_CYCLES and persistence >= MIN_PERSISTENCE
                     and explained >= MIN_EXPLAINED and periodic_pp > 0.0)
        out[i] = Oscillation(out[i].pp, out[i].rms, float(periodic_pp), 1.0 / float(f), int(crossings),
                             float(persistence), float(explained), bool(sustained))
    return out


def _solve(G: np.ndarray, b: np.ndarray, A: np.ndarray, y: np.ndarray) -> np.ndarray:
    """The least-squares coefficients of the whole window and its halves from their normal equations
    (the columns are near orthogonal over whole cycles, and an SVD costs ten times more); a singular
    system falls back to the SVD of its rows of ``A``."""
    half = len(y) // 2
    out = np.empty_like(b)
    for q, s in enumerate((slice(0, len(y)), slice(0, half), slice(half, len(y)))):
        try:
            out[q] = np.linalg.solve(G[q], b[q])
        except np.linalg.LinAlgError:
            out[q] = np.linalg.lstsq(A[:, s].T, y[s], rcond=None)[0]
    return out


@kernel
def _crossings(x: np.ndarray, hysteresis: float) -> int:
    """Crossings of zero by ``x`` that go from below -h/2 to above +h/2 or back."""
    h = 0.5 * hysteresis
    state, count = 0, 0
    for v in x:
        s = 1 if v > h else -1 if v < -h else 0
        if s and s != state:
            if state:
                count += 1
            state = s
    return count
