"""Full generated equations vs an independent Newton-Euler model of the tractor-semitrailer.

The reference below is written by hand from free-body diagrams (not from Kane's method): six
linear equations (force and yaw balance of both units, in tractor-frame components) in the six
unknowns v', r', phi'', the drive force D holding the forward speed and the hitch force (Hx, Hy).
"""

from __future__ import annotations

import math

import numpy as np
from combistab.derive import parameter_values
from combistab.engines import SchallamachTurner

TYRE = SchallamachTurner()


def newton_euler_drive(state, speed, p):
    """The drive force D [N] of the hand-written model (the fourth unknown of its solve)."""
    return newton_euler_solution(state, speed, p)[3]


def newton_euler_rhs(state, speed, p):
    """y' for y = (phi, v, r, dphi) of the two-unit vehicle; p maps parameter names to numbers."""
    z = newton_euler_solution(state, speed, p)
    return np.array([state[3], z[0], z[1], z[2]])


def newton_euler_solution(state, speed, p):
    """z = (v', r', phi'', D, Hx, Hy) of the two-unit vehicle at one state."""
    phi, v, r, dphi = state
    h, c = p["h_0"], p["c_1"]
    omega_b = r + dphi
    cos, sin = math.cos(phi), math.sin(phi)
    # Tyre forces: tractor wheels at (x, +-w/2) in the tractor frame, trailer wheels in its own.
    forces = newton_euler_outputs(state, speed, p)
    tractor_force = sum(forces[:4])
    tractor_moment = sum(p[f"x_0_{k}"] * s for k, s in zip((0, 0, 1, 1), forces[:4], strict=True))
    trailer_force = sum(forces[4:])
    trailer_moment = (p["x_1_0"] - c) * trailer_force  # about the trailer's mass centre
    m_a, m_b, i_a, i_b = p["m_0"], p["m_1"], p["I_0"], p["I_1"]
    # Unknowns z = (v', r', phi'', D, Hx, Hy); H acts on the trailer, -H on the tractor.
    matrix = np.zeros((6, 6))
    rhs = np.zeros(6)
    # Tractor, a1: m_a (-r v) = D - Hx, i.e. -D + Hx = m_a r v
    matrix[0, 3], matrix[0, 4] = -1.0, 1.0
    rhs[0] = m_a * r * v
    # Tractor, a2: m_a (v' + r V) = sum S - Hy
    matrix[1, 0], matrix[1, 5] = m_a, 1.0
    rhs[1] = tractor_force - m_a * r * speed
    # Tractor yaw: I_a r' = sum x S - h Hy
    matrix[2, 1], matrix[2, 5] = i_a, h
    rhs[2] = tractor_moment
    # Trailer mass centre acceleration, in tractor-frame components:
    # a_G = a_A + r' h a2 - r^2 h a1 + (r' + phi'') c b2 - omega_b^2 c b1,
    # a_A = (-r v) a1 + (v' + r V) a2,  b1 = (cos, sin),  b2 = (-sin, cos).
    known_1 = -r * v - r**2 * h - omega_b**2 * c * cos
    known_2 = r * speed - omega_b**2 * c * sin
    # Trailer, a1: m_b (known_1 + (r' + phi'') c (-sin)) = sum S (-sin) + Hx
    matrix[3, 1] = matrix[3, 2] = -m_b * c * sin
    matrix[3, 4] = -1.0
    rhs[3] = -trailer_force * sin - m_b * known_1
    # Trailer, a2: m_b (known_2 + v' + r' h + (r' + phi'') c cos) = sum S cos + Hy
    matrix[4, 0] = m_b
    matrix[4, 1] = m_b * (h + c * cos)
    matrix[4, 2] = m_b * c * cos
    matrix[4, 5] = -1.0
    rhs[4] = trailer_force * cos - m_b * known_2
    # Trailer yaw about its mass centre: I_b (r' + phi'') = sum (x - c) S - c (-sin Hx + cos Hy)
    matrix[5, 1] = matrix[5, 2] = i_b
    matrix[5, 4] = -c * sin
    matrix[5, 5] = c * cos
    rhs[5] = trailer_moment
    return np.linalg.solve(matrix, rhs)


def test_full_equations_match_newton_euler(derived, rng):
    derivation, vehicle = derived("tractor_semitrailer", 3)
    nominal = {str(k): v for k, v in parameter_values(vehicle).items()}
    for _ in range(100):
        # A random parameter point around the default vehicle (+-30 %), and a random state far
        # from the equilibrium (|phi| up to 0.5 rad, slip angles well into the sliding range).
        p = {name: value * rng.uniform(0.7, 1.3) for name, value in nominal.items()}
        speed = rng.uniform(5.0, 40.0)
        state = rng.uniform([-0.5, -2.0, -0.5, -0.5], [0.5, 2.0, 0.5, 0.5])
        reference = newton_euler_rhs(state, speed, p)
        generated = derivation.full.rhs(state, speed, derivation.parameter_vector(p))
        # 1e-10 relative: two exact formulations in double precision differ only by rounding in
        # the two 4x4 / 6x6 linear solves (condition numbers ~1e3-1e4 with these masses).
        assert np.max(np.abs(generated - reference)) <= 1e-10 * np.max(np.abs(reference))


def test_newton_euler_reference_is_not_trivially_equal():
    # Guard against a reference that agrees for the wrong reason: with the trailer's tyre
    # stiffness zeroed the trailer must swing freely, changing phi'' visibly.
    p = {"h_0": -2.1, "c_1": -6.6, "x_0_0": 1.1, "x_0_1": -2.4, "x_1_0": -7.7, "w_0_0": 2.6, "w_0_1": 2.6}
    p |= {"w_1_0": 2.4, "m_0": 7600.0, "m_1": 25400.0, "I_0": 46000.0, "I_1": 450000.0}
    p |= {
        f"{q}_{i}_{k}": val
        for (i, k) in ((0, 0), (0, 1), (1, 0))
        for q, val in (("Q", 3e4), ("C", 2e5), ("mu", 0.8))
    }
    loaded = newton_euler_rhs([0.1, 0.0, 0.0, 0.0], 25.0, p)
    p["C_1_0"] = 1e-9
    free = newton_euler_rhs([0.1, 0.0, 0.0, 0.0], 25.0, p)
    assert abs(loaded[3] - free[3]) > 0.1 * abs(loaded[3])


def newton_euler_outputs(state, speed, p):
    """Tyre forces [N] of the hand-written model, in model order (tractor L, R per axle, trailer)."""
    phi, v, r, dphi = state
    forces = []
    for k in (0, 1):
        x, w = p[f"x_0_{k}"], p[f"w_0_{k}"]
        for y in (w / 2, -w / 2):
            forces.append(
                TYRE.lateral_force(
                    (v + r * x) / (speed - r * y), p[f"Q_0_{k}"], p[f"C_0_{k}"], p[f"mu_0_{k}"]
                )
            )
    h, x, w = p["h_0"], p["x_1_0"], p["w_1_0"]
    along_b1 = speed * math.cos(phi) + (v + r * h) * math.sin(phi)
    along_b2 = -speed * math.sin(phi) + (v + r * h) * math.cos(phi)
    for y in (w / 2, -w / 2):
        tan_slip = (along_b2 + (r + dphi) * x) / (along_b1 - (r + dphi) * y)
        forces.append(TYRE.lateral_force(tan_slip, p["Q_1_0"], p["C_1_0"], p["mu_1_0"]))
    return forces


def test_drive_force_and_tyre_forces_match_newton_euler(derived, rng):
    derivation, vehicle = derived("tractor_semitrailer", 3)
    nominal = {str(k): v for k, v in parameter_values(vehicle).items()}
    for _ in range(50):
        p = {name: value * rng.uniform(0.7, 1.3) for name, value in nominal.items()}
        speed = rng.uniform(5.0, 40.0)
        state = rng.uniform([-0.5, -2.0, -0.5, -0.5], [0.5, 2.0, 0.5, 0.5])
        vector = derivation.parameter_vector(p)
        _, forces = derivation.full.tyre_outputs(state, speed, vector)
        expected = np.array(newton_euler_outputs(state, speed, p))
        # 1e-12: the same tyre law on slip ratios that differ only in rounding.
        assert np.max(np.abs(forces - expected)) <= 1e-12 * np.max(np.abs(expected))
        # The drive force is the unknown D of the hand model's 6x6 solve (z[3] there).
        drive = derivation.full.drive_force(state, speed, vector)
        reference = newton_euler_drive(state, speed, p)
        # 1e-9 of the largest tyre force: D is a small difference of large inertial and tyre
        # terms (it vanishes in straight running), solved through two different linear systems.
        assert abs(drive - reference) <= 1e-9 * np.max(np.abs(expected))
