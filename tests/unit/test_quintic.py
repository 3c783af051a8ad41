"""Batched quintic core: boundary solves and closed-form squared-derivative integrals."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from numpy.polynomial import polynomial as P
from scipy.integrate import quad

from controller.planning import quintic


@pytest.fixture
def batch():
    rng = np.random.default_rng(7)
    shape = (5, 4)
    values = {k: rng.uniform(-30, 30, shape) for k in ("p0", "v0", "a0", "p1", "v1", "a1")}
    values["T"] = rng.uniform(0.2, 120.0, shape)
    return values


def test_solve_meets_all_six_boundary_conditions(batch):
    c = quintic.solve(**batch)
    assert c.shape == (5, 4, 6)
    T = batch["T"]
    for order, start, end in ((0, "p0", "p1"), (1, "v0", "v1"), (2, "a0", "a1")):
        at0 = quintic.evaluate(c, np.zeros_like(T), order)
        atT = quintic.evaluate(c, T, order)
        np.testing.assert_allclose(at0, batch[start], rtol=0, atol=1e-9)
        np.testing.assert_allclose(atT, batch[end], rtol=0, atol=1e-9)


def test_solve_broadcasts_like_the_arrow_cluster():
    x_e = np.linspace(30, 100, 7)[:, None]
    T = np.linspace(1.5, 5.0, 3)[None, :]
    c = quintic.solve(p0=0.0, v0=22.0, a0=0.5, p1=x_e, v1=24.0, a1=0.0, T=T)
    assert c.shape == (7, 3, 6)
    np.testing.assert_allclose(quintic.evaluate(c, np.broadcast_to(T, (7, 3))), np.broadcast_to(x_e, (7, 3)), atol=1e-9)


def test_unit_and_plain_coefficients_describe_the_same_polynomial(batch):
    beta = quintic.solve_unit(**batch)
    c = quintic.solve(**batch)
    s = np.full(batch["T"].shape, 0.37)
    np.testing.assert_allclose(quintic.evaluate(beta, s), quintic.evaluate(c, s * batch["T"]), rtol=1e-9, atol=1e-9)


def test_solve_rejects_non_positive_duration():
    with pytest.raises(ValueError):
        quintic.solve(p0=0, v0=0, a0=0, p1=1, v1=0, a1=0, T=0.0)


@pytest.mark.parametrize("order", [0, 1, 2, 3])
def test_evaluate_derivatives_match_numpy_polyder(order):
    rng = np.random.default_rng(order)
    c = rng.normal(size=6)
    s = np.linspace(-2, 3, 11)
    np.testing.assert_allclose(quintic.evaluate(c, s, order), P.polyval(s, P.polyder(c, order)), rtol=1e-12)


@pytest.mark.parametrize("order", [0, 1, 2, 3])
@pytest.mark.parametrize("T", [0.3, 4.0, 85.0])
def test_closed_form_integral_equals_quadrature(order, T):
    rng = np.random.default_rng(int(10 * T) + order)
    c = rng.normal(size=6) / np.maximum(T, 1.0) ** np.arange(6)  # keep terms comparable over [0, T]
    deriv = P.polyder(c, order)
    numeric, err = quad(lambda s: P.polyval(s, deriv) ** 2, 0.0, T, epsabs=0, epsrel=1e-13, limit=200)
    assert quintic.integral_sq_derivative(c, T, order) == pytest.approx(numeric, rel=1e-10, abs=1e-14)


def test_integral_is_batched_and_positive_semidefinite():
    rng = np.random.default_rng(3)
    c = rng.normal(size=(8, 6))
    T = rng.uniform(0.5, 10, 8)
    vals = quintic.integral_sq_derivative(c, T, 2)
    assert vals.shape == (8,)
    assert np.all(vals >= 0)
    q = quintic.q_matrix(T, 2)
    assert np.allclose(q, np.swapaxes(q, -1, -2))
    assert np.all(np.linalg.eigvalsh(q) >= -1e-9 * np.abs(q).max())


def test_minimum_jerk_lane_change_has_the_textbook_integrals():
    # y from 0 to w in D with zero end slopes/curvatures: y = w (10u^3 - 15u^4 + 6u^5)
    w, D = 3.5, 60.0
    c = quintic.solve(p0=0, v0=0, a0=0, p1=w, v1=0, a1=0, T=D)
    assert quintic.integral_sq_derivative(c, D, 3) == pytest.approx(720 * w**2 / D**5, rel=1e-12)
    assert quintic.integral_sq_derivative(c, D, 2) == pytest.approx(120 * w**2 / (7 * D**3), rel=1e-12)


@given(
    coeffs=st.lists(st.floats(-1e3, 1e3), min_size=6, max_size=6), s=st.floats(-50.0, 250.0), order=st.integers(0, 3)
)
def test_scalar_evaluation_is_the_array_one_bit_for_bit(coeffs, s, order):
    """The control loop's per-step sample uses the plain-float Horner: the same number as numpy's."""
    assert quintic.evaluate_scalar(coeffs, s, order) == float(quintic.evaluate(np.array(coeffs), s, order))


def _horner(c, s):
    """Horner written out (the oracle): from zeros, ``out = out * s + c_j``, a new array each step."""
    out = np.zeros(np.broadcast_shapes(c.shape[:-1], np.shape(s)))
    for j in range(c.shape[-1] - 1, -1, -1):
        out = out * s + c[..., j]
    return out


@pytest.mark.parametrize("order", [0, 1, 2, 3])
@pytest.mark.parametrize("layout", ["one", "one_at_a_point", "batch", "rows"])
def test_evaluate_is_the_written_out_horner_bit_for_bit(order, layout):
    """``evaluate`` works in place and hands one polynomial's coefficients over as floats: every value
    (signed zeros included) and the result's type are those of the written-out recurrence."""
    rng = np.random.default_rng(order)
    for trial in range(40):
        shape = {"one": (6,), "one_at_a_point": (6,), "batch": (4, 3, 6), "rows": (2, 1, 6)}[layout]
        c = rng.normal(size=shape) * rng.choice([1e-9, 1.0, 1e3], size=shape)
        if trial % 3 == 0:  # zeros of either sign, the top coefficients among them
            c[..., rng.integers(3, 6)] = 0.0
            c[..., rng.integers(0, 6)] = -0.0
        s = {
            "one": rng.uniform(-5.0, 5.0, 50),
            "one_at_a_point": float(rng.uniform(-5.0, 5.0)),
            "batch": rng.uniform(-5.0, 5.0, (4, 3)),
            "rows": rng.uniform(-5.0, 5.0, (2, 7)),
        }[layout]
        if layout == "one":
            s[:3] = (0.0, -0.0, -1.0)
        got = quintic.evaluate(c, s, order)
        d = c @ quintic.derivative_matrix(order) if order else c
        want = _horner(d[..., : 6 - order], s)
        assert type(got) is type(want)
        assert np.shape(got) == np.shape(want) and np.asarray(got).tobytes() == np.asarray(want).tobytes()
