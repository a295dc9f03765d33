"""The normal-form code on the Bautin normal form in random linear coordinates (no vehicle).

w' = (mu(V) + i omega) w + c1 w |w|^2 + c2 w |w|^4, mu = s (V - V0), with w = x1 + i x2, plus
stable coordinates x3.. (x_k' = -k x_k; the centre manifold is x3.. = 0), all written in
y = T x for a random invertible T. The exact answers follow from the coordinates:
y = w q0 + conj(w q0) with q0 = T (1, -i, 0, ...) / 2, so with |q| = 1 the normal-form radius is
r = |q0| |w| and K3 = Re(c1) / |q0|^2, K5 = Re(c2) / |q0|^4; the cycle |w| = rho solves
mu + Re(c1) rho^2 + Re(c2) rho^4 = 0 exactly (no higher-order terms), and y_i has amplitude
2 rho |q0_i|.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from combistab.derive import predict_system

V0, SLOPE, OMEGA = 23.0, 0.04, 1.7


class Bautin:
    """The system above as a predict_system() input (linear(V), forms(V))."""

    def __init__(self, n, c1, c2, rng):
        self.n, self.c1, self.c2 = n, c1, c2
        self.t = rng.normal(size=(n, n)) + 2 * np.eye(n)
        self.t_inv = np.linalg.inv(self.t)

    def linear(self, speed):
        block = np.zeros((self.n, self.n))
        mu = SLOPE * (speed - V0)
        block[:2, :2] = [[mu, -OMEGA], [OMEGA, mu]]
        for k in range(2, self.n):
            block[k, k] = -float(k)
        return self.t @ block @ self.t_inv

    def _form(self, degree, c):
        def form(y):
            x = np.einsum("ij,...j->...i", self.t_inv, y)
            w, wb = x[..., 0] + 1j * x[..., 1], x[..., 0] - 1j * x[..., 1]  # analytic in complex y
            value = c * w * (w * wb) ** ((degree - 1) // 2)
            value_b = np.conj(c) * wb * (w * wb) ** ((degree - 1) // 2)
            out = np.zeros(x.shape, dtype=complex)
            out[..., 0], out[..., 1] = (value + value_b) / 2, (value - value_b) / 2j
            return np.einsum("ij,...j->...i", self.t, out)

        return form

    def forms(self, speed):
        return self._form(3, self.c1), self._form(5, self.c2)

    @property
    def q0(self):
        e = np.zeros(self.n, dtype=complex)
        e[0], e[1] = 1, -1j
        return self.t @ e / 2


CASES = {
    "4-D subcritical with fold": (4, 0.9 - 0.3j, -1.4 + 0.5j),
    "6-D supercritical": (6, -0.6 + 0.2j, -0.8 - 0.1j),
    "6-D subcritical, no fold": (6, 0.5 + 0.7j, 0.3 + 0.2j),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_bautin_coefficients_speed_and_fold(case, rng):
    n, c1, c2 = CASES[case]
    system = Bautin(n, c1, c2, rng)
    names = tuple(f"x{i}" for i in range(n))
    prediction = predict_system(
        system, vehicle="bautin", order=5, articulation_names=names, speed_range_mps=(1.0, 60.0)
    )
    c = prediction.critical
    q0 = np.linalg.norm(system.q0)
    # 1e-8: the exact answers above; V_c is found to 1e-10 m/s, the rest is linear algebra on
    # well-conditioned matrices (T = random + 2 I).
    assert c.speed_mps == pytest.approx(V0, rel=1e-8)
    assert c.frequency_rad_s == pytest.approx(OMEGA, rel=1e-8)
    assert c.growth_slope_per_m == pytest.approx(SLOPE, rel=1e-8)
    nf = prediction.normal_form
    assert nf.K3 == pytest.approx(c1.real / q0**2, rel=1e-8)
    assert nf.K5 == pytest.approx(c2.real / q0**4, rel=1e-8)
    assert nf.l1 == pytest.approx(c1.real / q0**2 / OMEGA, rel=1e-8)
    assert prediction.kind == ("subcritical" if c1.real > 0 else "supercritical")
    fold = prediction.fold
    if c1.real * c2.real < 0:
        # Fold of the exact cycle equation: mu = Re(c1)^2 / (4 Re(c2)), rho^2 = -Re(c1) / (2 Re(c2)).
        v_fold = V0 + c1.real**2 / (4 * c2.real * SLOPE)
        rho = math.sqrt(-c1.real / (2 * c2.real))
        assert fold[0] == pytest.approx(v_fold, rel=1e-8)
        for i, name in enumerate(names):
            assert fold[1][name] == pytest.approx(2 * rho * abs(system.q0[i]), rel=1e-8)
    else:
        assert fold is None


@pytest.mark.parametrize("case", sorted(CASES))
def test_bautin_amplitudes_are_the_exact_cycles(case, rng):
    n, c1, c2 = CASES[case]
    system = Bautin(n, c1, c2, rng)
    names = tuple(f"x{i}" for i in range(n))
    prediction = predict_system(system, vehicle="bautin", order=5, articulation_names=names)
    for speed in (V0 - 3.0, V0 - 0.5, V0 + 0.5, V0 + 3.0):
        mu = SLOPE * (speed - V0)
        # Exact cycles: positive roots rho^2 of Re(c2) rho^4 + Re(c1) rho^2 + mu = 0.
        roots = np.roots([c2.real, c1.real, mu])
        rhos = sorted(math.sqrt(r.real) for r in roots if abs(r.imag) < 1e-12 and r.real > 0)
        predicted = prediction.amplitudes(speed)
        assert len(predicted) == len(rhos)
        for amplitudes, rho in zip(predicted, rhos, strict=True):
            assert amplitudes["x0"] == pytest.approx(2 * rho * abs(system.q0[0]), rel=1e-8)


def test_stable_system_has_no_critical_speed(rng):
    system = Bautin(4, -1.0 + 0j, -1.0 + 0j, rng)
    prediction = predict_system(
        system, vehicle="bautin", order=5, articulation_names=("a",), speed_range_mps=(1.0, 20.0)
    )
    assert prediction.critical.speed_mps is None and prediction.kind is None
    assert prediction.document()["critical_speed_mps"] is None


def _curved_bautin(c1, c2, omega=1.3):
    """The Bautin field in x (x1 + i x2 = w; x3' = -2 x3, x4' = -3 x4) seen through the
    near-identity change y = x + g(x), g cubic and coupling the critical to the stable
    directions (so the centre manifold y3, y4 = g(x1, x2) is curved).

    Returns A and the degree-3 and degree-5 parts of the field in y as callables on (..., 4)
    complex arrays. The field F(y) = (I + Dg(x)) f(x), x = (id + g)^-1(y) by Newton, is exact;
    its homogeneous parts along y come from the Cauchy integral on |s| = rho (64 points)."""

    def f(x):
        w, wb = x[0] + 1j * x[1], x[0] - 1j * x[1]
        wdot = 1j * omega * w + c1 * w**2 * wb + c2 * w**3 * wb**2
        wbdot = -1j * omega * wb + np.conj(c1) * wb**2 * w + np.conj(c2) * wb**3 * w**2
        return np.array([(wdot + wbdot) / 2, (wdot - wbdot) / 2j, -2 * x[2], -3 * x[3]])

    def g(x):
        return np.array(
            [
                x[0] * x[2] ** 2 - x[1] ** 3 / 3,
                2 * x[0] ** 2 * x[3] + x[0] * x[1] ** 2,
                x[0] ** 3 + x[0] * x[1] ** 2 / 2 - x[1] ** 3,
                x[0] ** 2 * x[1] - 2 * x[1] ** 3 / 5,
            ]
        )

    def dg(x):
        return np.array(
            [
                [x[2] ** 2, -(x[1] ** 2), 2 * x[0] * x[2], 0],
                [4 * x[0] * x[3] + x[1] ** 2, 2 * x[0] * x[1], 0, 2 * x[0] ** 2],
                [3 * x[0] ** 2 + x[1] ** 2 / 2, x[0] * x[1] - 3 * x[1] ** 2, 0, 0],
                [2 * x[0] * x[1], x[0] ** 2 - 6 * x[1] ** 2 / 5, 0, 0],
            ]
        )

    def field(y):
        x = np.array(y, dtype=complex)
        for _ in range(60):
            step = np.linalg.solve(np.eye(4) + dg(x), x + g(x) - y)
            x = x - step
            if np.max(np.abs(step)) < 1e-17:
                break
        return (np.eye(4) + dg(x)) @ f(x)

    samples = 64
    unit = np.exp(2j * np.pi * np.arange(samples) / samples)
    rho = 0.05

    def part(degree):
        def homogeneous(v):
            v = np.asarray(v, dtype=complex)
            flat = v.reshape(-1, 4)
            out = []
            for u in flat:
                values = np.array([field(rho * z * u) for z in unit])
                out.append((values * unit[:, None] ** (-degree)).mean(axis=0) / rho**degree)
            return np.array(out).reshape(v.shape)

        return homogeneous

    linear = np.zeros((4, 4))
    linear[0, 1], linear[1, 0], linear[2, 2], linear[3, 3] = -omega, omega, -2.0, -3.0
    return linear, part(3), part(5)


@pytest.mark.parametrize(("c1", "c2"), [(0.7j, -1.1 + 0.3j), (0.4 - 0.2j, 0.9 + 0.1j)])
def test_normal_form_is_invariant_under_a_curved_centre_manifold(c1, c2):
    from combistab.derive import hopf_normal_form

    linear, cubic, quintic = _curved_bautin(c1, c2)
    nf = hopf_normal_form(linear, cubic, quintic)
    # q0 = (1, -i, 0, 0) / 2: |q0|^2 = 1/2. K3 = Re(c1) / |q0|^2 is invariant under any smooth
    # change of coordinates; K5 = Re(c2) / |q0|^4 is invariant where Re(c1) = 0 (the Bautin
    # point). The cubic change g makes h21 and h30 nonzero, so every term of c2 is exercised.
    assert np.max(np.abs(nf.h21)) > 0.1 and np.max(np.abs(nf.h30)) > 0.1
    # 1e-8 (absolute for K3 = 0, relative otherwise): the homogeneous parts come from a 64-point
    # Cauchy sum at rho = 0.05 of an exact field (rounding ~1e-16 / rho^5 ~ 1e-10 of the part).
    assert nf.K3 == pytest.approx(2 * c1.real, rel=1e-8, abs=1e-8)
    if c1.real == 0:
        assert nf.K5 == pytest.approx(4 * c2.real, rel=1e-8)
