"""7th-degree fits meet their boundary conditions; time scaling is exact and tight."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.linalg import null_space

from planning.errors import InvalidInputError
from planning.trajectory import (
    FitKind,
    RodLimits,
    fit_septic_piecewise,
    fit_septic_single,
    fit_trajectory,
    max_abs_derivative,
    ppoly_from_bspline,
    time_profile,
)


def _poly_derivs(coef: np.ndarray, x: float) -> np.ndarray:
    """(6, 3): f, f', f'' of monomial coefficients (6, 8) at x."""
    out = np.zeros((coef.shape[0], 3))
    for rod, c in enumerate(coef):
        p = np.polynomial.Polynomial(c)
        out[rod] = [p(x), p.deriv(1)(x), p.deriv(2)(x)]
    return out


def _random_samples(rng: np.random.Generator, m: int) -> tuple[np.ndarray, np.ndarray]:
    tau = np.sort(np.concatenate([[0.0, 1.0], rng.uniform(0, 1, m - 2)]))
    tau = np.unique(tau)
    base = rng.uniform(580, 780, 6)
    shape = np.sin(np.outer(tau, rng.uniform(0.5, 4, 6)) + rng.uniform(0, 3, 6))
    return tau, base + 30.0 * shape + rng.normal(0, 0.5, (len(tau), 6))


@settings(max_examples=60)
@given(seed=st.integers(0, 2**32 - 1), m=st.integers(4, 200))
def test_single_polynomial_meets_its_boundary_conditions(seed: int, m: int) -> None:
    rng = np.random.default_rng(seed)
    tau, y = _random_samples(rng, m)
    coef = fit_septic_single(tau, y)
    d0, d1 = _poly_derivs(coef, 0.0), _poly_derivs(coef, 1.0)
    scale = np.max(np.abs(y))
    assert np.allclose(d0[:, 0], y[0], rtol=0, atol=1e-9 * scale)
    assert np.allclose(d1[:, 0], y[-1], rtol=0, atol=1e-9 * scale)
    assert np.all(np.abs(d0[:, 1:]) <= 1e-9 * scale)
    assert np.all(np.abs(d1[:, 1:]) <= 1e-9 * scale)


@settings(max_examples=30)
@given(seed=st.integers(0, 2**32 - 1), m=st.integers(8, 120))
def test_kkt_solution_is_the_constrained_least_squares_optimum(seed: int, m: int) -> None:
    """Same answer as an independent null-space solve of min |A c - y| s.t. C c = d."""
    rng = np.random.default_rng(seed)
    tau, y = _random_samples(rng, m)
    coef = fit_septic_single(tau, y)
    a = np.vander(tau, 8, increasing=True)
    powers = np.arange(8)
    c = np.array(
        [
            (powers == 0).astype(float),
            np.ones(8),
            (powers == 1).astype(float),
            powers.astype(float),
            2.0 * (powers == 2),
            powers * (powers - 1.0),
        ]
    )
    z = null_space(c)
    for rod in range(6):
        d = np.array([y[0, rod], y[-1, rod], 0, 0, 0, 0])
        c0 = np.linalg.lstsq(c, d, rcond=None)[0]
        w = np.linalg.lstsq(a @ z, y[:, rod] - a @ c0, rcond=None)[0]
        ref = c0 + z @ w
        assert np.max(np.abs(a @ coef[rod] - a @ ref)) < 1e-6


def test_single_fit_recovers_an_admissible_septic_exactly() -> None:
    # f(tau) = l0 + (lf - l0) * (35 tau^4 - 84 tau^5 + 70 tau^6 - 20 tau^7) meets every condition
    tau = np.linspace(0, 1, 50)
    h = 35 * tau**4 - 84 * tau**5 + 70 * tau**6 - 20 * tau**7
    l0, lf = np.linspace(600, 650, 6), np.linspace(700, 610, 6)
    y = l0 + np.outer(h, lf - l0)
    coef = fit_septic_single(tau, y)
    expect = np.zeros((6, 8))
    expect[:, 0] = l0
    expect[:, 4:] = np.outer(lf - l0, [35, -84, 70, -20])
    assert np.allclose(coef, expect, atol=1e-7)


@settings(max_examples=30)
@given(seed=st.integers(0, 2**32 - 1), m=st.integers(3, 150))
def test_piecewise_fit_interpolates_is_c3_and_rests_at_the_ends(seed: int, m: int) -> None:
    rng = np.random.default_rng(seed)
    # path samples: roughly even spacing (jitter up to 30 %), smooth data plus noise
    base = np.linspace(0.0, 1.0, m)
    tau = base + np.r_[0.0, rng.uniform(-0.3, 0.3, m - 2) / (m - 1), 0.0]
    _, y = _random_samples(rng, m)
    y = y[:m] if len(y) >= m else np.resize(y, (m, 6))
    t = tau * 40.0
    pp = ppoly_from_bspline(fit_septic_piecewise(t, y))
    assert pp.c.shape[0] == 8  # degree 7 pieces
    assert np.allclose(pp(t), y, atol=1e-6)
    for nu in (1, 2):  # at rest: v = a = 0 (and jerk = 0, to rounding)
        assert np.max(np.abs(pp([0.0, t[-1]], nu))) <= 1e-9 * np.max(np.abs(y))
    assert np.max(np.abs(pp([0.0, t[-1]], 3))) <= 1e-6 * np.max(np.abs(y))
    inner = pp.x[1:-1]
    for nu in (0, 1, 2, 3):
        left = pp(inner - 1e-9, nu)
        right = pp(inner + 1e-9, nu)
        ref = 1.0 + np.max(np.abs(pp(t, nu)))
        assert np.max(np.abs(left - right)) <= 1e-5 * ref


def _straight_samples(distance_mm: float, m: int = 200) -> tuple[np.ndarray, np.ndarray]:
    s = np.linspace(0.0, distance_mm, m)
    direction = np.array([1.0, -0.5, 0.25, 0.8, -1.0, 0.1])
    return s, 650.0 + np.outer(s, direction)


def test_time_profile_matches_the_trapezoid_on_a_straight_motion() -> None:
    s, y = _straight_samples(40.0)
    lim = RodLimits(2.0, 1.0)
    # the fastest rod moves 1 mm per mm of s: trapezoid time D / v + v / a
    t = time_profile(s, y, lim, ramp_ends=False)
    assert t[-1] == pytest.approx(40.0 / 2.0 + 2.0 / 1.0, rel=2e-3)


@pytest.mark.parametrize("kind", list(FitKind))
def test_duration_is_the_shortest_for_which_the_limits_hold(kind: FitKind) -> None:
    s, y = _straight_samples(40.0)
    y = y + 3.0 * np.sin(s / 6.0)[:, None]  # a bending motion
    lim = RodLimits(2.0, 1.0)
    tr = fit_trajectory(s, y, lim, kind)
    v = tr.max_abs_velocity_mm_s.max()
    a = tr.max_abs_acceleration_mm_s2.max()
    assert v <= lim.v_max_mm_s and a <= lim.a_max_mm_s2
    tight = max(v / lim.v_max_mm_s, np.sqrt(a / lim.a_max_mm_s2))
    assert tight == pytest.approx(1.0, abs=1e-8)  # any shorter duration breaks a limit
    # exact maxima agree with dense sampling
    tt = np.linspace(0, tr.duration_s, 20001)
    assert np.max(np.abs(tr.evaluate(tt, 1))) <= v + 1e-12
    assert np.max(np.abs(tr.evaluate(tt, 1))) == pytest.approx(v, rel=1e-4)
    ends = tr.evaluate([0.0, tr.duration_s], 0)
    assert np.allclose(ends, y[[0, -1]], atol=1e-9)
    assert np.max(np.abs(tr.evaluate([0.0, tr.duration_s], 1))) <= 1e-9
    assert np.max(np.abs(tr.evaluate([0.0, tr.duration_s], 2))) <= 1e-9
    if kind is FitKind.SINGLE:
        assert tr.coefficients is not None and tr.coefficients.shape == (6, 8)
        # eq. 9 coefficients in seconds reproduce the trajectory
        tq = 0.37 * tr.duration_s
        direct = np.array([np.polyval(c[::-1], tq) for c in tr.coefficients])
        assert np.allclose(direct, tr.evaluate(tq)[0], atol=1e-9)
    else:
        assert tr.fit_max_error_mm < 1e-9


def test_at_rest_outside_the_motion() -> None:
    s, y = _straight_samples(10.0, 50)
    tr = fit_trajectory(s, y)
    assert np.allclose(tr.evaluate([-1.0])[0], y[0])
    assert np.allclose(tr.evaluate([tr.duration_s + 5.0])[0], y[-1])
    assert np.all(tr.evaluate([-1.0, tr.duration_s + 1.0], 1) == 0.0)
    assert np.all(tr.evaluate([-1.0, tr.duration_s + 1.0], 2) == 0.0)


def test_max_abs_derivative_is_exact_for_a_known_polynomial() -> None:
    # f = 20 tau^3 - 45 tau^4 + 36 tau^5 - 10 tau^6 has f' = 60 tau^2 (1 - tau)^3 ... use quintic
    tau = np.linspace(0, 1, 40)
    h = 35 * tau**4 - 84 * tau**5 + 70 * tau**6 - 20 * tau**7
    y = 600.0 + np.outer(h, np.ones(6))
    tr = fit_trajectory(tau, y, RodLimits(1000.0, 1000.0), FitKind.SINGLE, sample_t_s=tau)
    pp = tr.ppoly
    vmax = max_abs_derivative(pp, 1)
    # septic smoothstep: max h' = 35/16 at tau = 1/2, in mm per tau; scaled by 1 / t_f
    assert vmax[0] * tr.duration_s == pytest.approx(35.0 / 16.0, rel=1e-9)


def test_bad_samples_are_rejected() -> None:
    s, y = _straight_samples(10.0, 20)
    with pytest.raises(InvalidInputError, match="strictly increasing"):
        fit_trajectory(s[::-1], y)
    with pytest.raises(InvalidInputError, match="do not move"):
        fit_trajectory(s, np.full_like(y, 650.0))
    with pytest.raises(InvalidInputError):
        RodLimits(0.0, 1.0)
    with pytest.raises(InvalidInputError):
        fit_septic_single(np.linspace(0, 2, 5), np.zeros((5, 6)))
