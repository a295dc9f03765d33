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
    assert nf.l1 == pytest.approx(nf.K3 / OMEGA, rel=1e-12)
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
