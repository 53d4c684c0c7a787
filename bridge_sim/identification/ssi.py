"""Covariance-driven stochastic subspace identification (SSI-cov) with uncertainty.

Under broadband ambient excitation the output correlations of a linear structure are its
free decay: R_k = E[y_{t+k} y_t^T] = C A^(k-1) G (Peeters & De Roeck 1999). The block
Toeplitz matrix of lags 1..2i-1 factors as T = O_i Gamma_i (observability times reversed
controllability); its SVD gives O_i to any model order n, and A from the shift structure
of O_i. The poles of A, at every order n = 2, 4, ..., n_max, form the stabilisation
diagram; physical modes are the poles that come back, order after order, at the same
frequency, damping and shape.

Steps, each a function of plain arrays (inspectable as pyOMA2's are):

1. ``correlations``: R_k per block of the window, lag 0..2i-1, by FFT, skipping missing
   (NaN) samples: every lag's sum is divided by the number of valid pairs it had. With
   more than MAX_REFS channels the correlations are taken against MAX_REFS reference
   channels only (reference-based SSI-cov, Peeters & De Roeck 1999): R_k is k x r, the
   Toeplitz matrix (i k) x (i r), and the lags can span a period of the lowest mode
   whatever the number of channels (``pick_references`` chooses them).
2. ``stabilisation_diagram``: SVD of T once, poles at every order, each flagged stable
   against the order below (frequency within 1 %, damping within 10 %, MAC >= 0.95).
3. ``select_modes``: stable poles clustered (average linkage on |df|/f + (1 - MAC)); a
   cluster stable at a quarter of the orders or more is a mode; the estimate is the
   25 %-trimmed mean of its poles (one per order).
4. Uncertainty: delete-one-block jackknife over the window's blocks (default 10). Each
   replicate repeats 2 at the mode's own orders on the correlations without that block
   and takes the trimmed mean of the poles nearest the estimate; var = (B-1)/B
   sum (theta_b - mean)^2 (Efron & Stein; the blocks are long against the correlation
   time, so they are nearly independent). Against Monte Carlo on a known 3-mode system
   (tests) it is right to -15 %/+40 %, on the safe side for damping. It is cheaper than
   the first-order perturbation of Reynders, Pintelon & De Roeck (2008), which needs the
   same block statistics plus the SVD's sensitivities.

5. Finite-record bias (``finite_record_bias``): the damping of a mode identified from T
   seconds of its ambient response reads high by about c / (omega T) (absolute, whatever
   the damping): the decay rate zeta omega of a randomly excited oscillator estimated
   from T seconds is biased by about c / T (for the Ornstein-Uhlenbeck process, the
   complex envelope of such a mode, the maximum-likelihood estimate has c = 2). For this
   SSI-cov c = BIAS_DECAY = 1.0 +- 0.23, measured on five synthetic truths (1-4 modes,
   zeta 0.0015-0.003, 0.35 and 1.1 Hz, 1 h and 6000 s, 5 and 20 Hz; 370 records); a
   Whittle maximum-likelihood fit of the periodogram on the same records reads c = 2. It
   is subtracted from each mode's damping (and from each jackknife replicate's, with its
   own length); docs/identification.md ("Damping near Uc") has the figures.

Units: acc [m/s^2] (any unit: the identification is linear), fs [Hz], frequencies [Hz],
damping ratios [1].
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import fft as sfft

from .errors import IdentificationError

STABLE_F = 0.01
STABLE_ZETA = 0.10
STABLE_MAC = 0.95
MAX_DAMPING = 0.20   # poles damped more are noise (or the excitation's colour), not modes
MAX_ROWS = 400       # i * references: the Toeplitz matrix's columns, bounded for speed
MAX_REFS = 8         # reference channels (all channels when there are this many or fewer)
MIN_PERIODS = 10     # a window holds at least this many periods of fmin
BIAS_DECAY = 1.0     # finite-record bias of the decay rate zeta omega: BIAS_DECAY / T (measured)


def finite_record_bias(frequency_hz, duration_s):
    """The damping ratio's finite-record bias BIAS_DECAY / (omega T) [1] of a mode at
    frequency_hz identified from duration_s seconds of data (module docstring, step 5):
    subtract it from the estimate. Same shape as frequency_hz."""
    return BIAS_DECAY / (2 * math.pi * np.asarray(frequency_hz, float) * duration_s)


@dataclass(frozen=True)
class Correlations:
    """Per-block lagged sums: sums (B, L+1, k, k) and pair counts, same shape."""

    sums: np.ndarray
    counts: np.ndarray

    def mean(self, drop: int | None = None) -> np.ndarray:
        """R (L+1, k, k), R[j] = E[y(t + j) y(t)^T], optionally without block ``drop``."""
        s, c = self.sums.sum(axis=0), self.counts.sum(axis=0)
        if drop is not None:
            s, c = s - self.sums[drop], c - self.counts[drop]
        return s / np.maximum(c, 1)


def pick_references(acc: np.ndarray, count: int = MAX_REFS) -> np.ndarray:
    """Indices (sorted) of ``count`` reference channels of acc (n, k): the channel of
    largest RMS first, then each time the channel least correlated (largest |rho| at lag
    0 to those already picked, smallest) so that the references see different mode
    shapes (a channel at a node of one mode is picked for the others). All channels when
    k <= count."""
    n, k = acc.shape
    if k <= count:
        return np.arange(k)
    x = np.where(np.isfinite(acc), acc, 0.0)
    rms = np.sqrt(np.mean(x * x, axis=0))
    rho = np.abs(np.corrcoef(x, rowvar=False))
    rho = np.where(np.isfinite(rho), rho, 1.0)
    picked = [int(np.argmax(rms))]
    while len(picked) < count:
        score = rho[:, picked].max(axis=1)
        score[picked] = np.inf
        picked.append(int(np.argmin(score)))
    return np.array(sorted(picked))


def correlations(acc: np.ndarray, max_lag: int, blocks: int = 10,
                 refs=None) -> Correlations:
    """Lagged output correlations of acc (n, k) for lags 0..max_lag, in ``blocks`` blocks,
    against the reference channels ``refs`` (indices; None: all): sums (B, L+1, k, r).

    NaN samples are skipped (their products count for nothing, in the sum and in the
    pair count); pairs across block borders are left out (a fraction max_lag / block
    length of the pairs)."""
    n, k = acc.shape
    refs = np.arange(k) if refs is None else np.asarray(refs, int)
    r = len(refs)
    edges = np.linspace(0, n, blocks + 1).astype(int)
    sums = np.zeros((blocks, max_lag + 1, k, r))
    counts = np.zeros_like(sums)
    for b in range(blocks):
        x = acc[edges[b]:edges[b + 1]]
        m = x.shape[0]
        valid = np.isfinite(x)
        nfft = sfft.next_fast_len(m + max_lag, real=True)
        X = sfft.rfft(np.where(valid, x, 0.0), nfft, axis=0)
        # S[j, a, c] = sum_t x_a(t + j) x_ref_c(t)
        sums[b] = sfft.irfft(X[:, :, None] * X[:, refs].conj()[:, None, :], nfft,
                             axis=0)[:max_lag + 1]
        if valid.all():
            counts[b] = (m - np.arange(max_lag + 1))[:, None, None]
        else:
            M = sfft.rfft(valid.astype(float), nfft, axis=0)
            c = sfft.irfft(M[:, :, None] * M[:, refs].conj()[:, None, :], nfft,
                           axis=0)[:max_lag + 1]
            counts[b] = np.round(c)
    return Correlations(sums, counts)


def toeplitz(R: np.ndarray, i: int) -> np.ndarray:
    """Block Toeplitz (i k, i r) of lags 1..2i-1 [R: (L+1, k, r)]: block (a, c) =
    R[i + a - c]."""
    k, r = R.shape[1], R.shape[2]
    T = np.empty((i * k, i * r))
    for a in range(i):
        for c in range(i):
            T[a * k:(a + 1) * k, c * r:(c + 1) * r] = R[i + a - c]
    return T


@dataclass(frozen=True)
class Poles:
    """Poles of one model order: frequency [Hz], damping [1], shapes (k, p) complex."""

    order: int
    frequency_hz: np.ndarray
    damping: np.ndarray
    shapes: np.ndarray
    stable: np.ndarray


class Realisation:
    """The SVD of the Toeplitz matrix, factored once for every order up to n_max: with
    O = U_n S_n^(1/2) and the QR factors of O without its last block row, the state
    matrix of order n is A_n = R_n^-1 (Q^T O_down)_n (QR columns nest), so each order
    costs one triangular solve and one n x n eigenproblem."""

    def __init__(self, R: np.ndarray, block_rows: int, n_max: int, fs: float):
        k = R.shape[1]
        U, s, _ = np.linalg.svd(toeplitz(R, block_rows), full_matrices=False)
        O = U[:, :n_max] * np.sqrt(s[:n_max])
        self.Q, self.Rr = np.linalg.qr(O[:-k])
        self.M = self.Q.T @ O[k:]
        self.C = O[:k]
        self.fs = fs
        self.singular_values = s

    def poles(self, n: int, fmin: float, fmax: float):
        """(frequency [Hz], damping [1], shapes (k, p)) of order n in [fmin, fmax]."""
        A = _solve_upper(self.Rr[:n, :n], self.M[:n, :n])
        mu, psi = np.linalg.eig(A)
        sel = mu.imag > 0
        mu, psi = mu[sel], psi[:, sel]
        lam = np.log(mu) * self.fs
        f = np.abs(lam) / (2 * math.pi)
        z = -lam.real / np.abs(lam)
        keep = (f >= fmin) & (f <= fmax) & (z > 0) & (z < MAX_DAMPING)
        return f[keep], z[keep], self.C[:, :n] @ psi[:, keep]


def _solve_upper(r: np.ndarray, b: np.ndarray) -> np.ndarray:
    """R^-1 B for an upper triangular R: LAPACK's trtrs, the very call
    scipy.linalg.solve_triangular makes, without its per-call input checks and batch
    wrapper (a third of its cost at these sizes, called once per order and jackknife
    replicate). R and B are finite here: they come out of an SVD and a QR."""
    from scipy.linalg import LinAlgError
    from scipy.linalg.lapack import get_lapack_funcs

    b = np.array(b)  # trtrs overwrites a copy, as solve_triangular's
    trtrs, = get_lapack_funcs(('trtrs',), (r, b))
    if r.flags.f_contiguous:
        x, info = trtrs(r, b, overwrite_b=True, lower=False, trans=0)
    else:  # trtrs takes Fortran order: the transposed system, as solve_triangular
        x, info = trtrs(r.T, b, overwrite_b=True, lower=True, trans=1)
    if info > 0:
        raise LinAlgError(f'singular matrix: resolution failed at diagonal {info - 1}')
    return x


def mac(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Modal assurance criterion between the columns of a (k, p) and b (k, q): (p, q)."""
    num = np.abs(a.conj().T @ b) ** 2
    den = np.outer(np.sum(np.abs(a) ** 2, axis=0), np.sum(np.abs(b) ** 2, axis=0))
    return num / np.maximum(den, 1e-300)


@dataclass(frozen=True)
class Diagram:
    """The stabilisation diagram: poles of every order and what the SVD was built from."""

    poles: tuple  # of Poles, by increasing order
    block_rows: int
    fs: float
    fmin: float
    fmax: float
    singular_values: np.ndarray


def stabilisation_diagram(R: np.ndarray, fs: float, block_rows: int, orders,
                          fmin: float, fmax: float) -> Diagram:
    """Poles of every order in ``orders`` (even, increasing), each flagged stable against
    the previous order (STABLE_F, STABLE_ZETA, STABLE_MAC)."""
    orders = list(orders)
    real = Realisation(R, block_rows, max(orders), fs)
    out, prev = [], None
    for n in orders:
        f, z, phi = real.poles(n, fmin, fmax)
        stable = np.zeros(f.size, bool)
        if prev is not None and prev[0].size and f.size:
            df = np.abs(f[:, None] - prev[0][None, :]) / f[:, None]
            j = np.argmin(df, axis=1)
            dz = np.abs(z - prev[1][j]) / z
            m = mac(phi, prev[2])[np.arange(f.size), j]
            stable = (df[np.arange(f.size), j] < STABLE_F) & (dz < STABLE_ZETA) & \
                (m >= STABLE_MAC)
        out.append(Poles(n, f, z, phi, stable))
        prev = (f, z, phi)
    return Diagram(tuple(out), block_rows, fs, fmin, fmax, real.singular_values)


@dataclass(frozen=True)
class Mode:
    """One identified mode. shape: real mode shape at the channels, max |.| = 1."""

    frequency_hz: float
    damping_ratio: float
    frequency_std_hz: float
    damping_ratio_std: float
    shape: tuple
    channels: tuple
    order: int
    stable_orders: int

    def to_dict(self) -> dict:
        return {'frequency_hz': self.frequency_hz, 'damping_ratio': self.damping_ratio,
                'damping_ratio_std': _json(self.damping_ratio_std),
                'frequency_std_hz': _json(self.frequency_std_hz),
                'shape': dict(zip(self.channels, self.shape)),
                'model_order': self.order, 'stable_orders': self.stable_orders}


def _json(x):
    return float(x) if math.isfinite(x) else None


def real_shape(phi: np.ndarray) -> np.ndarray:
    """Complex shape (k,) rotated onto its largest component, real part, max |.| = 1."""
    j = int(np.argmax(np.abs(phi)))
    r = (phi * np.exp(-1j * np.angle(phi[j]))).real
    return r / np.max(np.abs(r))


def centre(values) -> float:
    """The 25 %-trimmed mean over a mode's orders: robust to a stray pole like the median,
    smooth like the mean (the jackknife of a median is inconsistent)."""
    # scipy.stats.trim_mean's own steps (the same partition, slice and mean: the same
    # bits), without its array-API wrapper, which cost 1 ms a call, 88 calls a window
    a = np.asarray(values, float)
    if a.size == 0 or np.isnan(a).any():  # trim_mean's nan_policy='propagate'
        return math.nan
    low = int(0.25 * a.size)
    return float(np.mean(np.partition(a, (low, a.size - low - 1))[low:a.size - low]))


@dataclass(frozen=True)
class Pick:
    """A mode picked from the stabilisation diagram: a cluster of stable poles."""

    orders: tuple  # the model orders of its poles, one pole each
    frequency_hz: float  # trimmed mean over those orders
    damping_ratio: float  # trimmed mean over those orders
    shape: np.ndarray  # complex, of the pole nearest the frequency
    seen: int  # number of orders it was seen at


def select_modes(diagram: Diagram, min_fraction: float = 0.25) -> list[Pick]:
    """Clusters of stable poles seen at >= min_fraction of the orders, as ``Pick``s by
    frequency. The
    frequency and damping are the trimmed means over the cluster's orders (one pole each),
    the shape that of the pole nearest that frequency."""
    from scipy.cluster.hierarchy import fcluster, linkage

    rows = [(p.order, p.frequency_hz[j], p.damping[j], p.shapes[:, j])
            for p in diagram.poles for j in np.flatnonzero(p.stable)]
    need = max(3, int(math.ceil(min_fraction * len(diagram.poles))))
    if len(rows) < need:
        return []
    f = np.array([r[1] for r in rows])
    phi = np.column_stack([r[3] for r in rows])
    d = np.abs(f[:, None] - f[None, :]) / np.maximum(f[:, None], f[None, :]) \
        + (1 - mac(phi, phi))
    iu = np.triu_indices(len(rows), 1)
    labels = fcluster(linkage(d[iu], 'average'), 0.02, criterion='distance')
    modes = []
    for lab in np.unique(labels):
        idx = np.flatnonzero(labels == lab)
        fm = np.median(f[idx])
        best = {}
        for j in idx:  # one pole per order: the nearest the cluster's median frequency
            o = rows[j][0]
            if o not in best or abs(f[j] - fm) < abs(f[best[o]] - fm):
                best[o] = j
        if len(best) < need:
            continue
        idx = np.array(sorted(best.values()))
        med_f = centre(f[idx])
        med_z = centre([rows[j][2] for j in idx])
        j = idx[int(np.argmin(np.abs(f[idx] - med_f)))]
        orders = tuple(rows[j2][0] for j2 in idx)
        modes.append(Pick(orders, med_f, med_z, rows[j][3], len(best)))
    modes.sort(key=lambda m: m.frequency_hz)
    kept = []  # two clusters of one mode (e.g. split by a shape change): keep the larger
    for m in modes:
        if kept and abs(m.frequency_hz / kept[-1].frequency_hz - 1) < STABLE_F:
            if m.seen > kept[-1].seen:
                kept[-1] = m
            continue
        kept.append(m)
    return kept


def jackknife(corr: Correlations, fs: float, diagram: Diagram, picks: list[Pick],
              duration_s: float | None = None) -> list:
    """(frequency std, damping std) of each pick by delete-one-block jackknife: each
    replicate takes, at each of the pick's orders, the pole nearest it (frequency and
    MAC) and the trimmed mean over those orders, as the estimate itself was made; with
    ``duration_s`` (the window's data [s]) each replicate's damping is corrected by the
    finite-record bias of its own length, (B - 1) / B of the window's."""
    B = corr.sums.shape[0]
    reps = np.full((len(picks), B, 2), np.nan)
    for b in range(B):
        real = Realisation(corr.mean(drop=b), diagram.block_rows,
                           diagram.poles[-1].order, fs)
        cache = {}
        for m, pick in enumerate(picks):
            orders, f0, phi0 = pick.orders, pick.frequency_hz, pick.shape
            got = []
            for n in orders:
                if n not in cache:
                    cache[n] = real.poles(n, diagram.fmin * 0.9, diagram.fmax * 1.1)
                f, z, phi = cache[n]
                if f.size == 0:
                    continue
                score = np.abs(f / f0 - 1) + (1 - mac(phi, phi0[:, None])[:, 0])
                j = int(np.argmin(score))
                if abs(f[j] / f0 - 1) < 0.05:
                    got.append((f[j], z[j]))
            if len(got) >= max(1, len(orders) // 2):
                got = np.array(got)
                fr = centre(got[:, 0])
                zr = centre(got[:, 1])
                if duration_s is not None:
                    zr -= float(finite_record_bias(fr, duration_s * (B - 1) / B))
                reps[m, b] = fr, zr
    out = []
    for m in range(len(picks)):
        r = reps[m][np.isfinite(reps[m, :, 0])]
        if len(r) < max(3, B // 2):
            out.append((math.nan, math.nan))
            continue
        nb = len(r)
        var = (nb - 1) / nb * np.sum((r - r.mean(axis=0)) ** 2, axis=0)
        out.append((float(np.sqrt(var[0])), float(np.sqrt(var[1]))))
    return out


def default_block_rows(fs: float, fmin: float, references: int) -> int:
    """i: the lags 1..2i-1 span about one period of fmin, bounded to i r <= MAX_ROWS."""
    i = int(math.ceil(fs / (2 * fmin)))
    return max(4, min(i, MAX_ROWS // references))


def default_fmax(fs: float, fmin: float, references: int) -> float:
    """The band's top when none is given: 0.4 fs, or lower where, at the rate of 5 fmax
    the record is then decimated to, the lags 1..2i-1 within i r <= MAX_ROWS would not
    span half a period of fmin: fmax = 2 (2 i_max - 1) fmin / 5 (at fmin 0.1 Hz: 3.96 Hz
    with 8 references, 7.96 Hz with 4). Half a period, as the bound already gives an 8
    channel record at 20 Hz; longer lags in time added noise poles (measured)."""
    i_max = max(4, MAX_ROWS // references)
    return min(0.4 * fs, 2 * (2 * i_max - 1) * fmin / 5)


def check_window(n: int, fs: float, fmin: float, i: int, blocks: int) -> None:
    duration = n / fs
    # relative 1e-9: a rate estimated from decimal stamps (20.000000000001 Hz) must not
    # turn exactly 10 periods into 9.9999999999
    if duration * fmin < MIN_PERIODS * (1 - 1e-9):
        raise IdentificationError(
            f'window of {duration:.4g} s holds {duration * fmin:.4g} periods of the lowest '
            f'frequency searched ({fmin:g} Hz); at least {MIN_PERIODS} are needed: use a '
            'longer window or a higher fmin')
    if n < blocks * 4 * (2 * i):
        raise IdentificationError(
            f'window of {n} samples is too short for {blocks} blocks of 4 x {2 * i} lags '
            f'(block rows {i}); use a longer window')
