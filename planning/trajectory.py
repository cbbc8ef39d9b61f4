"""Rod-length trajectories in time: 7th-degree fits, time scaling, evaluation (paper 4.2).

Input is the inverse kinematics of the smoothed path sampled along its arc
length: ``s_k`` (any increasing path coordinate, e.g. the pose-metric arc length
in mm) and ``L_k`` (six rod lengths, mm). Output is a :class:`RodTrajectory`:
six rod lengths as piecewise polynomials of time, at rest (``v = a = 0``) at
both ends, with ``|v| <= v_max`` and ``|a| <= a_max`` on every rod.

Defaults
--------
``v_max = 2 mm/s`` and ``a_max = 1 mm/s^2`` per rod. A fracture reduction moves
slowly against the tension of the soft tissue, which relaxes under slow,
steady traction; reduction robots are commanded at a few mm/s, and 2 mm/s moves
the fragment of the paper's case about 45 mm in well under a minute. 1 mm/s^2
reaches that speed in 2 s over 2 mm, so the motion is essentially constant-speed
with gentle starts and stops (no jolt to the limb). Both are configurable.

Two fits
--------
``single`` (the paper, eq. 9-13): one 7th-degree polynomial per rod,
``f(0) = l_0``, ``f(t_f) = l_f``, ``f' = f'' = 0`` at both ends, least squares to
the IK samples. With time scaled to ``tau = t / t_f`` in [0, 1] this is an
equality-constrained least-squares problem solved *exactly* by one linear KKT
solve (in the Legendre basis of ``2 tau - 1`` for conditioning, converted to
monomials afterwards). Six constraints leave two free coefficients, so one
polynomial cannot follow a long, bending path closely; it is kept as the
paper's option and compared in the benchmark.

``piecewise`` (default): a 7th-degree spline interpolating the IK samples at
their times (``scipy.interpolate.make_interp_spline(k=7)``) with clamped ends
``v = a = j = 0`` (jerk too: the six extra conditions a septic interpolant
needs). Pieces are degree 7 and the spline is C6 at the samples, so more than
the required C3. It reproduces the path closely because it passes through every
IK sample; samples are dense (``sample_spacing_mm``) so the ringing a
high-degree interpolant can show between them is far below the FK tolerance.

Time scaling
------------
The sample times come from a time-optimal-style profile along the path (a
forward/backward pass on ``x = ds/dt^2`` under the six rods' velocity and
acceleration limits, as in TOPP-RA's discretisation), refined by local time
stretching of the *fitted* spline (intervals where it exceeds a limit are
slowed, slack ones sped up). The result is finally scaled uniformly by the
exact factor ``lambda = max(max|v|/v_max, sqrt(max|a|/a_max))``, which makes it
the shortest duration with that time shape for which the limits hold: maxima of
``|v|`` and ``|a|`` are found exactly from the roots of the next derivative on
every polynomial piece. For the single polynomial this is the paper's ``t_f``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import StrEnum

import numpy as np
from numpy.polynomial import legendre as npleg
from numpy.polynomial import polynomial as nppoly
from numpy.typing import ArrayLike
from scipy.interpolate import BSpline, CubicSpline, PPoly, make_interp_spline

from planning.errors import InvalidInputError
from planning.units import FloatArray

DEFAULT_V_MAX_MM_S = 2.0
"""Default rod velocity limit, mm/s (see module docstring)."""
DEFAULT_A_MAX_MM_S2 = 1.0
"""Default rod acceleration limit, mm/s^2 (see module docstring)."""
DEFAULT_SAMPLE_SPACING_MM = 0.25
"""Default spacing of the IK samples along the path (pose metric, mm)."""
DEGREE = 7
_SAFETY = 1.0 + 1e-9  # the limits hold strictly after rounding
_STRETCH_ROUNDS = 12
_RAMP_SAMPLES = 4


class FitKind(StrEnum):
    PIECEWISE = "piecewise"
    SINGLE = "single"


@dataclass(frozen=True)
class RodLimits:
    """Per-rod velocity and acceleration limits (mm/s, mm/s^2), each in (0, 1000]."""

    v_max_mm_s: float = DEFAULT_V_MAX_MM_S
    a_max_mm_s2: float = DEFAULT_A_MAX_MM_S2

    def __post_init__(self) -> None:
        for name in ("v_max_mm_s", "a_max_mm_s2"):
            value = float(getattr(self, name))
            if not (np.isfinite(value) and 0.0 < value <= 1000.0):
                raise InvalidInputError(f"{name} must be in (0, 1000], got {value}")


@dataclass(frozen=True)
class RodTrajectory:
    """Six rod lengths as polynomials of time on ``[0, duration_s]``.

    Attributes
    ----------
    kind : FitKind
    duration_s : float
    ppoly : scipy.interpolate.PPoly
        Breakpoints in seconds, values ``(6,)`` mm; one piece for ``single``.
    sample_t_s : (M,) float
        Times assigned to the IK samples.
    sample_s : (M,) float
        Path coordinate of the samples (as passed to :func:`fit_trajectory`).
    sample_lengths_mm : (M, 6) float
        The IK samples.
    coefficients : (6, 8) float or None
        ``single`` only: ``a_0 ... a_7`` of eq. 9 per rod, ``t`` in seconds.
    max_abs_velocity_mm_s, max_abs_acceleration_mm_s2 : (6,) float
        Exact maxima over ``[0, duration_s]``.
    fit_max_error_mm : float
        Largest ``|f(t_k) - L_k|`` over the samples (0 up to rounding for ``piecewise``).
    """

    kind: FitKind
    duration_s: float
    ppoly: PPoly = field(repr=False)
    sample_t_s: FloatArray = field(repr=False)
    sample_s: FloatArray = field(repr=False)
    sample_lengths_mm: FloatArray = field(repr=False)
    coefficients: FloatArray | None
    max_abs_velocity_mm_s: FloatArray
    max_abs_acceleration_mm_s2: FloatArray
    fit_max_error_mm: float

    def evaluate(self, t_s: ArrayLike, derivative: int = 0) -> FloatArray:
        """Rod lengths (mm) or their ``derivative``-th time derivative, ``(N, 6)``.

        Outside ``[0, duration_s]`` the robot is at rest: lengths are held and every
        derivative is zero.
        """
        if derivative not in (0, 1, 2, 3):
            raise InvalidInputError(f"derivative must be 0..3, got {derivative}")
        t = np.atleast_1d(np.asarray(t_s, dtype=float))
        if not np.all(np.isfinite(t)):
            raise InvalidInputError("t_s must be finite")
        inside = (t >= 0.0) & (t <= self.duration_s)
        tc = np.clip(t, 0.0, self.duration_s)
        out = np.asarray(self.ppoly(tc, derivative), dtype=float).reshape(-1, 6)
        if derivative > 0:
            out[~inside] = 0.0
        return out

    def path_coordinate(self, t_s: ArrayLike) -> FloatArray:
        """The path coordinate ``s`` at times ``t_s`` (linear between the samples)."""
        return np.asarray(
            np.interp(np.asarray(t_s, dtype=float), self.sample_t_s, self.sample_s), dtype=float
        )


# --------------------------------------------------------------------------------------
# the paper's single polynomial: exact equality-constrained least squares (KKT)
# --------------------------------------------------------------------------------------


def _legendre_basis(x: FloatArray, derivative: int) -> FloatArray:
    """``(len(x), 8)``: d^m/dtau^m of P_j(2 tau - 1) at ``x = 2 tau - 1``."""
    cols = []
    for j in range(DEGREE + 1):
        c0 = np.zeros(j + 1)
        c0[j] = 1.0
        c = np.asarray(npleg.legder(c0, derivative, scl=2.0) if derivative else c0, dtype=float)
        cols.append(npleg.legval(x, c))
    return np.stack(cols, axis=-1)


def fit_septic_single(tau: ArrayLike, lengths_mm: ArrayLike) -> FloatArray:
    """Paper eq. 9-13: one 7th-degree polynomial per rod by exact constrained least squares.

    Minimises ``sum_k (f(tau_k) - L_k)^2`` subject to ``f(0) = L_0``, ``f(1) = L_end``,
    ``f'(0) = f'(1) = f''(0) = f''(1) = 0`` (derivatives in ``tau``) with one KKT solve::

        [ 2 A^T A   C^T ] [coef]   [ 2 A^T y ]
        [ C         0   ] [ mu ] = [ d       ]

    Parameters
    ----------
    tau : (M,) float
        Normalised sample times in [0, 1], ``tau[0] = 0``, ``tau[-1] = 1``, increasing.
    lengths_mm : (M, 6) float
        Samples to fit; the first and last rows are the boundary values.

    Returns
    -------
    (6, 8) float
        Monomial coefficients ``b_0 ... b_7`` in ``tau``:
        ``f(tau) = sum_j b_j tau^j``.
    """
    tt = np.asarray(tau, dtype=float)
    y = np.asarray(lengths_mm, dtype=float)
    if tt.ndim != 1 or y.shape != (len(tt), 6) or len(tt) < 2:
        raise InvalidInputError(f"need (M,) tau and (M, 6) lengths, got {tt.shape}, {y.shape}")
    if not (abs(tt[0]) < 1e-12 and abs(tt[-1] - 1.0) < 1e-12 and np.all(np.diff(tt) > 0)):
        raise InvalidInputError("tau must increase from 0 to 1")
    l0, lf = y[0], y[-1]
    yc = y - l0  # centred: small numbers, l0 restored exactly below
    x = 2.0 * tt - 1.0
    a = _legendre_basis(x, 0)
    ends = np.array([-1.0, 1.0])
    c = np.concatenate(
        [_legendre_basis(ends, 0), _legendre_basis(ends, 1), _legendre_basis(ends, 2)]
    )  # rows: f(0), f(1), f'(0), f'(1), f''(0), f''(1)
    d = np.zeros((6, 6))
    d[1] = lf - l0
    kkt = np.zeros((DEGREE + 1 + 6, DEGREE + 1 + 6))
    kkt[: DEGREE + 1, : DEGREE + 1] = 2.0 * a.T @ a
    kkt[: DEGREE + 1, DEGREE + 1 :] = c.T
    kkt[DEGREE + 1 :, : DEGREE + 1] = c
    rhs = np.concatenate([2.0 * a.T @ yc, d], axis=0)
    sol = np.linalg.solve(kkt, rhs)
    leg = sol[: DEGREE + 1]  # (8, 6) Legendre coefficients in x
    out = np.zeros((6, DEGREE + 1))
    shift = np.array([-1.0, 2.0])  # x = 2 tau - 1
    for rod in range(6):
        px = npleg.leg2poly(leg[:, rod])
        p_tau: FloatArray = np.zeros(1)
        power: FloatArray = np.ones(1)
        for cj in px:
            p_tau = np.asarray(nppoly.polyadd(p_tau, cj * power), dtype=float)
            power = np.asarray(nppoly.polymul(power, shift), dtype=float)
        coef = np.zeros(DEGREE + 1)
        coef[: len(p_tau)] = p_tau[: DEGREE + 1]
        out[rod] = coef
    # the boundary conditions at tau = 0 hold by construction; make them exact
    out[:, 0] = l0
    out[:, 1] = 0.0
    out[:, 2] = 0.0
    return out


def _single_ppoly(coef_tau: FloatArray, tf: float) -> tuple[PPoly, FloatArray]:
    """PPoly in seconds and the eq. 9 coefficients ``a_j = b_j / t_f^j``."""
    a = coef_tau / tf ** np.arange(DEGREE + 1)[None, :]
    c = a[:, ::-1].T[:, None, :]  # (8, 1, 6), highest power first
    return PPoly(c, np.array([0.0, tf])), a


# --------------------------------------------------------------------------------------
# piecewise septic interpolation
# --------------------------------------------------------------------------------------

_ZERO6 = np.zeros(6)
_CLAMPED = ([(1, _ZERO6), (2, _ZERO6), (3, _ZERO6)], [(1, _ZERO6), (2, _ZERO6), (3, _ZERO6)])


def fit_septic_piecewise(t_s: ArrayLike, lengths_mm: ArrayLike) -> BSpline:
    """7th-degree spline through ``(t_k, L_k)`` with ``v = a = j = 0`` at both ends.

    Parameters
    ----------
    t_s : (M,) float, increasing, M >= 2
    lengths_mm : (M, 6) float

    Returns
    -------
    BSpline
        Degree 7, C6 at the samples, values ``(6,)``.
    """
    t = np.asarray(t_s, dtype=float)
    y = np.asarray(lengths_mm, dtype=float)
    if t.ndim != 1 or y.shape != (len(t), 6) or len(t) < 2 or not np.all(np.diff(t) > 0):
        raise InvalidInputError("need increasing (M,) times and (M, 6) lengths, M >= 2")
    l0 = y[0]
    spl = make_interp_spline(t, y - l0, k=DEGREE, bc_type=_CLAMPED)
    return BSpline(spl.t, spl.c + l0[None, :], DEGREE, extrapolate=False)


# --------------------------------------------------------------------------------------
# exact extrema and time scaling
# --------------------------------------------------------------------------------------


def ppoly_from_bspline(spl: BSpline) -> PPoly:
    """Piecewise-polynomial form of a vector-valued BSpline (Taylor data at each breakpoint)."""
    k = int(spl.k)
    x = np.unique(spl.t[k : len(spl.t) - k])
    left = x[:-1]
    c = np.empty((k + 1, len(left), *np.shape(spl.c)[1:]))
    fact = 1.0
    for m in range(k + 1):
        if m > 0:
            fact *= m
        c[k - m] = np.asarray(spl(left, m), dtype=float) / fact
    return PPoly(c, x)


def max_abs_derivative(pp: PPoly, derivative: int) -> FloatArray:
    """Exact ``max |d^m f/dt^m|`` over the PPoly's domain, per value column ``(6,)``.

    Candidates are the breakpoints and the real roots of the next derivative on
    every piece.
    """
    x = pp.x
    c = pp.c
    out = np.zeros(c.shape[2])
    for col in range(c.shape[2]):
        p = PPoly(c[:, :, col], x)
        d = p.derivative(derivative) if derivative else p
        dd = d.derivative(1)
        roots = np.asarray(dd.roots(discontinuity=False, extrapolate=False), dtype=float)
        cand = np.concatenate([x, roots[np.isfinite(roots)]])
        out[col] = float(np.max(np.abs(d(cand))))
    return out


def _scale_factor(vmax: FloatArray, amax: FloatArray, limits: RodLimits) -> float:
    return float(
        max(
            np.max(vmax) / limits.v_max_mm_s,
            np.sqrt(np.max(amax) / limits.a_max_mm_s2),
        )
    )


def time_profile(
    s: ArrayLike, lengths_mm: ArrayLike, limits: RodLimits, ramp_ends: bool = True
) -> FloatArray:
    """Near time-optimal sample times along the path under the rod limits.

    A forward/backward pass on ``x = (ds/dt)^2`` with piecewise constant ``s''``
    (TOPP-RA's discretisation, with the acceleration bounds evaluated at the
    current grid point), starting and ending at rest. With ``ramp_ends`` the
    acceleration bounds are scaled by ``sqrt(d / d_ramp)`` within ``d_ramp`` of
    either end (a few samples, at most the plain profile's acceleration phase),
    so ``s''`` grows from zero like ``t^2``, as the clamped fit requires; without
    it this is the plain time-optimal profile.

    Parameters
    ----------
    s : (M,) float, increasing
    lengths_mm : (M, 6) float

    Returns
    -------
    (M,) float
        Times in seconds, ``t[0] = 0``.
    """
    ss = np.asarray(s, dtype=float)
    y = np.asarray(lengths_mm, dtype=float)
    m = len(ss)
    spline = CubicSpline(ss, y, bc_type="natural")
    d1 = np.asarray(spline(ss, 1), dtype=float)
    d2 = np.asarray(spline(ss, 2), dtype=float)
    vmax, amax = limits.v_max_mm_s, limits.a_max_mm_s2
    speed = np.max(np.abs(d1), axis=1)
    x_cap = np.where(speed > 1e-12, (vmax / np.maximum(speed, 1e-300)) ** 2, np.inf)
    curv = np.max(np.abs(d2), axis=1)
    x_cap = np.minimum(x_cap, np.where(curv > 1e-12, amax / np.maximum(curv, 1e-300), np.inf))
    x_cap = np.minimum(x_cap, 1e12)

    def u_bounds(k: int, x: float) -> tuple[float, float]:
        a1, a2 = d1[k], d2[k]
        hi, lo = np.inf, -np.inf
        pos = a1 > 1e-12
        neg = a1 < -1e-12
        if np.any(pos):
            hi = min(hi, float(np.min((amax - a2[pos] * x) / a1[pos])))
            lo = max(lo, float(np.max((-amax - a2[pos] * x) / a1[pos])))
        if np.any(neg):
            hi = min(hi, float(np.min((-amax - a2[neg] * x) / a1[neg])))
            lo = max(lo, float(np.max((amax - a2[neg] * x) / a1[neg])))
        return lo, hi

    ds = np.diff(ss)
    mid = 0.5 * (ss[:-1] + ss[1:])

    def passes(ramp: FloatArray) -> FloatArray:
        xf = np.zeros(m)
        for k in range(m - 1):
            _, hi = u_bounds(k, xf[k])
            xf[k + 1] = min(x_cap[k + 1], max(xf[k] + 2.0 * ds[k] * ramp[k] * hi, 0.0))
        xb = np.zeros(m)
        for k in range(m - 1, 0, -1):
            lo, _ = u_bounds(k, xb[k])
            xb[k - 1] = min(xf[k - 1], max(xb[k] - 2.0 * ds[k - 1] * ramp[k - 1] * lo, 0.0))
        return xb

    xb = passes(np.ones(m - 1))
    # Starting and stopping: the fit is at rest with zero acceleration and jerk at both
    # ends, so the profile's acceleration must grow from zero too. Scale the bounds by
    # sqrt(d / d_ramp) within d_ramp of either end (d: path distance to the end), which
    # makes s'' ~ t^2 at the ends; d_ramp is where the plain profile stops accelerating.
    if ramp_ends:
        capped = np.nonzero(xb >= 0.999 * x_cap)[0]
        if capped.size:
            d_ramp = max(float(ss[capped[0]] - ss[0]), float(ss[-1] - ss[capped[-1]]), 1e-9)
        else:
            d_ramp = 0.5 * float(ss[-1] - ss[0])
        d_ramp = min(d_ramp, _RAMP_SAMPLES * float(np.mean(ds)))
        dist = np.minimum(mid - ss[0], ss[-1] - mid)
        xb = passes(np.minimum(1.0, np.sqrt(dist / d_ramp)))
    xb[0] = 0.0
    xb[-1] = 0.0
    floor = 1e-6 * float(np.max(xb)) if np.max(xb) > 0 else 1.0
    xb[1:-1] = np.maximum(xb[1:-1], floor)
    sq = np.sqrt(xb)
    dt = 2.0 * ds / (sq[:-1] + sq[1:])
    return np.concatenate([[0.0], np.cumsum(dt)])


def _interval_ratios(spl: BSpline, t: FloatArray, limits: RodLimits, sub: int = 8) -> FloatArray:
    """Per interval, ``max(|v|/v_max, sqrt(|a|/a_max))`` on ``sub`` points inside it."""
    f = np.linspace(0.0, 1.0, sub + 1)
    tt = (t[:-1, None] + f[None, :] * np.diff(t)[:, None]).ravel()
    v = np.abs(np.asarray(spl(tt, 1))).max(axis=1).reshape(len(t) - 1, sub + 1).max(axis=1)
    a = np.abs(np.asarray(spl(tt, 2))).max(axis=1).reshape(len(t) - 1, sub + 1).max(axis=1)
    return np.asarray(
        np.maximum(v / limits.v_max_mm_s, np.sqrt(a / limits.a_max_mm_s2)), dtype=float
    )


def _validate_samples(s: ArrayLike, lengths_mm: ArrayLike) -> tuple[FloatArray, FloatArray]:
    ss = np.asarray(s, dtype=float)
    y = np.asarray(lengths_mm, dtype=float)
    if ss.ndim != 1 or y.shape != (len(ss), 6):
        raise InvalidInputError(f"need (M,) s and (M, 6) lengths, got {ss.shape}, {y.shape}")
    if len(ss) < 3:
        raise InvalidInputError(f"need at least 3 path samples, got {len(ss)}")
    if not (np.all(np.isfinite(ss)) and np.all(np.isfinite(y))):
        raise InvalidInputError("path samples must be finite")
    if not np.all(np.diff(ss) > 0):
        raise InvalidInputError("path coordinate s must be strictly increasing")
    if np.max(np.abs(y - y[0])) < 1e-9:
        raise InvalidInputError("the rods do not move along this path (zero-length motion)")
    return ss, y


def fit_trajectory(
    s: ArrayLike,
    lengths_mm: ArrayLike,
    limits: RodLimits | None = None,
    kind: FitKind = FitKind.PIECEWISE,
    sample_t_s: ArrayLike | None = None,
) -> RodTrajectory:
    """Timed rod trajectory through IK samples, at rest at both ends, within the limits.

    Parameters
    ----------
    s : (M,) float
        Increasing path coordinate of the samples (e.g. pose arc length, mm).
    lengths_mm : (M, 6) float
        IK rod lengths at the samples; the first and last rows are the start and
        goal lengths and are met exactly.
    limits : RodLimits, optional
    kind : FitKind
        ``PIECEWISE`` (default) or the paper's ``SINGLE`` polynomial.
    sample_t_s : (M,) float, optional
        Time shape to use instead of the built-in profile (scaled to fit the limits).

    Returns
    -------
    RodTrajectory
        The shortest duration (for its time shape) with ``|v| <= v_max``,
        ``|a| <= a_max`` on every rod.
    """
    lim = limits or RodLimits()
    ss, y = _validate_samples(s, lengths_mm)
    if sample_t_s is not None:
        t = np.asarray(sample_t_s, dtype=float)
        if t.shape != ss.shape or abs(t[0]) > 0 or not np.all(np.diff(t) > 0):
            raise InvalidInputError("sample_t_s must increase from 0 with one time per sample")
    else:
        t = time_profile(ss, y, lim)
        if kind is FitKind.PIECEWISE:
            t = _stretch(t, y, lim)
    tau = t / t[-1]

    if kind is FitKind.SINGLE:
        coef_tau = fit_septic_single(tau, y)
        pp_tau, _ = _single_ppoly(coef_tau, 1.0)
        lam = (
            _scale_factor(max_abs_derivative(pp_tau, 1), max_abs_derivative(pp_tau, 2), lim)
            * _SAFETY
        )
        pp, coef = _single_ppoly(coef_tau, lam)
        times = tau * lam
        fit_err = float(np.max(np.abs(np.asarray(pp(times)) - y)))
        return RodTrajectory(
            kind=kind,
            duration_s=lam,
            ppoly=pp,
            sample_t_s=times,
            sample_s=ss,
            sample_lengths_mm=y,
            coefficients=coef,
            max_abs_velocity_mm_s=max_abs_derivative(pp, 1),
            max_abs_acceleration_mm_s2=max_abs_derivative(pp, 2),
            fit_max_error_mm=fit_err,
        )

    spl_tau = fit_septic_piecewise(tau, y)
    pp_tau = ppoly_from_bspline(spl_tau)
    lam = _scale_factor(max_abs_derivative(pp_tau, 1), max_abs_derivative(pp_tau, 2), lim)
    lam *= _SAFETY
    times = tau * lam
    spl = fit_septic_piecewise(times, y)
    pp = ppoly_from_bspline(spl)
    return RodTrajectory(
        kind=kind,
        duration_s=float(times[-1]),
        ppoly=pp,
        sample_t_s=times,
        sample_s=ss,
        sample_lengths_mm=y,
        coefficients=None,
        max_abs_velocity_mm_s=max_abs_derivative(pp, 1),
        max_abs_acceleration_mm_s2=max_abs_derivative(pp, 2),
        fit_max_error_mm=float(np.max(np.abs(np.asarray(pp(times)) - y))),
    )


def _stretch(t: FloatArray, y: FloatArray, lim: RodLimits) -> FloatArray:
    """Local time stretching of the fitted spline towards every interval just at its limit.

    Each round rescales every interval by its limit ratio (widened over its
    neighbours, damped by ``gamma``); a round that does not shorten the duration
    (after exact global scaling) is rejected and ``gamma`` halved.
    """

    def score(tt: FloatArray) -> tuple[float, FloatArray]:
        rho = _interval_ratios(fit_septic_piecewise(tt, y), tt, lim)
        return float(tt[-1] * np.max(rho)), rho

    best_t = t
    best_tf, rho = score(t)
    gamma = 0.7
    for _ in range(_STRETCH_ROUNDS):
        wide = np.maximum(rho, np.maximum(np.r_[rho[0], rho[:-1]], np.r_[rho[1:], rho[-1]]))
        dt = np.diff(best_t) * np.clip(wide, 0.5, 2.0) ** gamma
        trial = np.concatenate([[0.0], np.cumsum(dt)])
        tf, trial_rho = score(trial)
        if tf < best_tf * (1.0 - 1e-4):
            best_t, best_tf, rho = trial, tf, trial_rho
        else:
            gamma *= 0.5
            if gamma < 0.05:
                break
    return best_t
