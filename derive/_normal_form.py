"""Hopf normal form of an odd polynomial vector field: first and second Lyapunov coefficients.

For y' = A y + F3(y) + F5(y) + O(|y|^7) with F3, F5 homogeneous of degree 3 and 5 (the truncated
equations of a mirror-symmetric vehicle have no even terms) and A with a simple pair +-i omega,
write F3(y) = C(y, y, y) / 3! and F5(y) = E(y, y, y, y, y) / 5! with symmetric multilinear C, E,
recovered from F3, F5 by polarization,

    M(x_1, ..., x_d) = sum over subsets S of {1..d} of (-1)^(d - |S|) F(sum_{i in S} x_i).

Normalization (Kuznetsov, "Elements of Applied Bifurcation Theory", 3rd ed., sec. 3.5 and 8.7):
A q = i omega q, A^T p = -i omega p, <p, q> = conj(p) . q = 1, and |q| = 1. On the centre manifold
y = z q + conj(z q) + sum h_jk z^j conj(z)^k / (j! k!), the normal form is

    z' = (i omega) z + c1 z |z|^2 + c2 z |z|^4,   so   r' = nu1 r + K3 r^3 + K5 r^5,  r = |z|,

with nu1 the real part of the critical eigenvalue (Re lambda = (d sigma / dV)(V - V_c) near V_c)
and, since the quadratic and quartic terms vanish (B = D = 0 in Kuznetsov's notation),

    c1  = <p, C(q, q, conj q)> / 2
    h30 = (3 i omega I - A)^-1 C(q, q, q)
    h21 : (i omega I - A) h21 = C(q, q, conj q) - 2 c1 q,   <p, h21> = 0   (bordered solve)
    c2  = <p, E(q, q, q, conj q, conj q) + 3 C(q, q, conj h21) + 6 C(q, conj q, h21)
              + C(conj q, conj q, h30)> / 12

(the order-5 homological equation for z^3 conj(z)^2, solvable because p annihilates the range of
i omega I - A). K3 = Re c1, l1 = K3 / omega (the first Lyapunov coefficient), K5 = Re c2,
l2 = K5 / omega. l1 does not depend on the choice of coordinates; l2 is invariant where l1 = 0
(the generalized-Hopf point), and elsewhere is the value for the normalization <p, h21> = 0.
A trajectory on the cycle of radius r has y_i(t) ~ 2 r |q_i| cos(omega t + arg q_i): the
amplitude of y_i is 2 r |q_i|.

References
----------
Yu. A. Kuznetsov, "Elements of Applied Bifurcation Theory", Springer (3rd ed. 2004), eqns (3.20),
(8.23). Yu. A. Kuznetsov, "Numerical normalization techniques for all codim 2 bifurcations of
equilibria in ODE's", SIAM J. Numer. Anal. 36 (1999).
"""

from __future__ import annotations

import itertools
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

Form = Callable[[np.ndarray], np.ndarray]
"""A homogeneous polynomial map y -> F(y), y of shape (..., n), complex allowed."""

NORMALIZATION = (
    "A q = i omega q, A^T p = -i omega p, <p, q> = conj(p).q = 1, |q| = 1; y = 2 Re(z q) + O(|z|^3)"
)


def multilinear(form: Form, degree: int, *vectors: np.ndarray) -> np.ndarray:
    """The symmetric multilinear map M(x_1..x_d) with form(y) = M(y, ..., y) / d!, by polarization."""
    if len(vectors) != degree:
        raise ValueError(f"need {degree} vectors, got {len(vectors)}")
    sums, signs = [], []
    for size in range(1, degree + 1):
        for subset in itertools.combinations(range(degree), size):
            sums.append(sum(vectors[i] for i in subset))
            signs.append((-1) ** (degree - size))
    values = form(np.array(sums))
    return np.tensordot(np.array(signs, dtype=float), values, axes=1)


@dataclass(frozen=True)
class HopfNormalForm:
    """Normal-form data at a Hopf point (see the module docstring for definitions).

    q, p : ndarray, shape (n,), complex; omega in rad/s; c1, c2 complex; K3 [1/(s)] per unit r^2,
    K5 per unit r^4 (r is the normal-form amplitude, dimensionless in y's units).
    """

    omega: float
    q: np.ndarray
    p: np.ndarray
    c1: complex
    c2: complex | None
    h21: np.ndarray
    h30: np.ndarray

    @property
    def K3(self) -> float:
        return float(self.c1.real)

    @property
    def K5(self) -> float | None:
        return None if self.c2 is None else float(self.c2.real)

    @property
    def l1(self) -> float:
        return self.K3 / self.omega

    @property
    def l2(self) -> float | None:
        return None if self.c2 is None else self.K5 / self.omega


def critical_eigenvectors(a: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
    """omega, q, p of the eigenvalue pair nearest the imaginary axis (Im > 0), normalized.

    |q| = 1 with its largest component real and positive; <p, q> = 1.
    """
    values, vectors = np.linalg.eig(a)
    candidates = [i for i in range(len(values)) if values[i].imag > 0]
    if not candidates:
        raise ValueError("A has no complex eigenvalue pair: no Hopf point")
    i = min(candidates, key=lambda k: abs(values[k].real))
    omega = float(values[i].imag)
    q = vectors[:, i] / np.linalg.norm(vectors[:, i])
    k = int(np.argmax(np.abs(q)))
    q = q * (abs(q[k]) / q[k])
    # A^T p = conj(lambda) p  <=>  A^T conj(p) = lambda conj(p): conj(p) is the eigenvector of A^T
    # for lambda itself.
    left_values, left_vectors = np.linalg.eig(a.T)
    p = np.conj(left_vectors[:, int(np.argmin(np.abs(left_values - values[i])))])
    p = p / np.conj(np.vdot(p, q))
    return omega, q, p


def hopf_normal_form(a: np.ndarray, cubic: Form, quintic: Form | None = None) -> HopfNormalForm:
    """Normal-form coefficients of y' = A y + cubic(y) + quintic(y) at a Hopf point of A.

    Parameters
    ----------
    a : ndarray, shape (n, n)
        The Jacobian at the Hopf point (one pair +-i omega, the rest off the imaginary axis).
    cubic, quintic : callable
        F3 and F5 as maps of (..., n) complex arrays; ``quintic=None`` computes c1 only.
    """
    omega, q, p = critical_eigenvectors(a)
    n = len(q)
    qb = np.conj(q)
    identity = np.eye(n)
    c3_qqqb = multilinear(cubic, 3, q, q, qb)
    c1 = 0.5 * np.vdot(p, c3_qqqb)
    h30 = np.linalg.solve(3j * omega * identity - a, multilinear(cubic, 3, q, q, q))
    bordered = np.zeros((n + 1, n + 1), dtype=complex)
    bordered[:n, :n] = 1j * omega * identity - a
    bordered[:n, n] = q
    bordered[n, :n] = np.conj(p)
    rhs = np.concatenate([c3_qqqb - 2 * c1 * q, [0.0]])
    h21 = np.linalg.solve(bordered, rhs)[:n]
    c2 = None
    if quintic is not None:
        total = (
            multilinear(quintic, 5, q, q, q, qb, qb)
            + 3 * multilinear(cubic, 3, q, q, np.conj(h21))
            + 6 * multilinear(cubic, 3, q, qb, h21)
            + multilinear(cubic, 3, qb, qb, h30)
        )
        c2 = complex(np.vdot(p, total) / 12)
    return HopfNormalForm(omega=omega, q=q, p=p, c1=complex(c1), c2=c2, h21=h21, h30=h30)
