"""Batched quintic polynomials: boundary-value solves and closed-form integrals.

The arrow cluster (eq. 7) needs one quintic per candidate for y(x) and for x(t),
each fixed by position, first and second derivative at both ends. Coefficients
are ascending, ``p(s) = c0 + c1 s + ... + c5 s^5``, in a trailing axis of length 6;
every function broadcasts over the leading axes.

Solving: the start conditions give c0..c2 directly, leaving a 3x3 system in the
duration T for c3..c5. In normalised time u = s/T the system matrix is the same
for every T, so its inverse is a constant (``_END_INV``): :func:`solve_unit` returns
the normalised coefficients beta_j = c_j T^j and :func:`solve` rescales them.

Integrals (eqs 9-10): the paper's "length", "curvature" and "curvature variation"
terms are integrals of the squared 1st, 2nd and 3rd derivative. For a polynomial
``int_0^T (p^(r))^2 ds = c^T Q_r(T) c`` with
``Q_r[i, j] = i!/(i-r)! * j!/(j-r)! * T^(i+j-2r+1) / (i+j-2r+1)`` (i, j >= r), exact,
no quadrature. For normalised coefficients the same integral is
``T^(1-2r) beta^T Q_r(1) beta``.
"""

from __future__ import annotations

from collections.abc import Sequence
from functools import cache
from math import factorial

import numpy as np
from numpy.typing import ArrayLike, NDArray

DEGREE = 5
NUM_COEFFS = DEGREE + 1

# Inverse of the end-condition matrix for beta3..beta5 at u = 1:
# rows = (value, 1st, 2nd derivative) of (u^3, u^4, u^5); classic minimum-jerk weights.
_END_INV = np.linalg.inv(np.array([[1.0, 1.0, 1.0], [3.0, 4.0, 5.0], [6.0, 12.0, 20.0]]))
_END_INV.setflags(write=False)


def solve_unit(
    *, p0: ArrayLike, v0: ArrayLike, a0: ArrayLike, p1: ArrayLike, v1: ArrayLike, a1: ArrayLike, T: ArrayLike
) -> NDArray[np.float64]:
    """Normalised coefficients beta (..., 6) with ``p(s) = sum_j beta_j (s/T)^j``.

    p0, v0, a0 are value, slope and second derivative at s = 0; p1, v1, a1 at s = T.
    All arguments broadcast together; T must be > 0.
    """
    p0, v0, a0, p1, v1, a1, T = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (p0, v0, a0, p1, v1, a1, T)))
    if np.any(T <= 0):
        raise ValueError("quintic duration T must be > 0")
    beta = np.empty(p0.shape + (NUM_COEFFS,))
    vs, as_ = v0 * T, a0 * T * T  # start slope / curvature in normalised time
    beta[..., 0] = p0
    beta[..., 1] = vs
    beta[..., 2] = 0.5 * as_
    # residual end conditions after the start terms, then the constant 3x3 inverse
    rhs = np.stack([p1 - p0 - vs - 0.5 * as_, v1 * T - vs - as_, a1 * T * T - as_], axis=-1)
    beta[..., 3:] = rhs @ _END_INV.T
    return beta


def denormalise(beta: ArrayLike, T: ArrayLike) -> NDArray[np.float64]:
    """Coefficients in s from normalised ones: c_j = beta_j / T^j."""
    beta = np.asarray(beta, dtype=float)
    T = np.asarray(T, dtype=float)[..., None]
    return beta / T ** np.arange(NUM_COEFFS)


def solve(
    *, p0: ArrayLike, v0: ArrayLike, a0: ArrayLike, p1: ArrayLike, v1: ArrayLike, a1: ArrayLike, T: ArrayLike
) -> NDArray[np.float64]:
    """Coefficients c (..., 6), ascending in s, of the quintic meeting both ends (eq. 7)."""
    return denormalise(solve_unit(p0=p0, v0=v0, a0=a0, p1=p1, v1=v1, a1=a1, T=T), T)


@cache  # read-only, built once per order: evaluate() runs on every control step
def derivative_matrix(order: int) -> NDArray[np.float64]:
    """D (6, 6) with ``(c @ D)`` the coefficients of the ``order``-th derivative."""
    d = np.zeros((NUM_COEFFS, NUM_COEFFS))
    for j in range(order, NUM_COEFFS):
        d[j, j - order] = factorial(j) / factorial(j - order)
    d.setflags(write=False)
    return d


def evaluate(coeffs: ArrayLike, s: ArrayLike, order: int = 0) -> NDArray[np.float64]:
    """``p^(order)(s)``; ``coeffs[..., j]`` broadcasts against ``s`` (Horner)."""
    c = np.asarray(coeffs, dtype=float) @ derivative_matrix(order) if order else np.asarray(coeffs, dtype=float)
    s = np.asarray(s, dtype=float)
    if c.ndim == 1:  # one polynomial (a trajectory's): its coefficients as plain floats, the cheapest operand
        out, cols = np.zeros(s.shape), c.tolist()
    else:
        out, cols = np.zeros(np.broadcast_shapes(c.shape[:-1], s.shape)), [c[..., j] for j in range(NUM_COEFFS)]
    for j in range(NUM_COEFFS - 1 - order, -1, -1):  # in place: the same products and sums as out * s + c_j
        out *= s
        out += cols[j]
    return out if out.ndim else out[()]  # a 0-d result as a scalar, as numpy's operators return it


def evaluate_scalar(coeffs: Sequence[float], s: float, order: int = 0) -> float:
    """:func:`evaluate` of one polynomial at one point in plain floats: the same products and
    sums in the same order, so the same number, without numpy's cost per call on tiny arrays
    (one trajectory sample per control step)."""
    out = 0.0
    for j in range(NUM_COEFFS - 1, order - 1, -1):
        out = out * s + coeffs[j] * (factorial(j) / factorial(j - order)) if order else out * s + coeffs[j]
    return out


def q_matrix(T: ArrayLike, order: int) -> NDArray[np.float64]:
    """Q_order(T) (..., 6, 6) so that ``int_0^T (p^(order))^2 ds = c^T Q c``."""
    T = np.asarray(T, dtype=float)
    j = np.arange(NUM_COEFFS)
    f = np.array([factorial(k) / factorial(k - order) if k >= order else 0.0 for k in j])
    e = j[:, None] + j[None, :] - 2 * order + 1
    e_safe = np.where(e > 0, e, 1)  # rows/cols below `order` are zeroed by f anyway
    q: NDArray[np.float64] = (f[:, None] * f[None, :] / e_safe) * T[..., None, None] ** e_safe
    return q


def integral_sq_derivative(coeffs: ArrayLike, T: ArrayLike, order: int) -> NDArray[np.float64]:
    """``int_0^T (p^(order)(s))^2 ds`` in closed form (eqs 9-10), batched."""
    c = np.asarray(coeffs, dtype=float)
    q = q_matrix(T, order)
    out: NDArray[np.float64] = np.einsum("...i,...ij,...j->...", c, q, c)
    return out
