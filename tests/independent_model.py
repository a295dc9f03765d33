"""An independent Newton-Euler model of any chain of units, written from the vehicle-file contract.

Nothing here comes from combistab: the file is read with ``tomllib``, the static loads, the
per-wheel tyre parameters and the Schallamach-Turner law are computed from the contract
(``shared/vehicle-format.md``), and the equations of motion are the free-body balances of every
unit, solved numerically at each state. It is the reference for ``derive/``'s generated
equations and for the engines (tests/test_independent_model.py) and the model whose normal form
is computed numerically in tests/test_independent_normal_form.py.

Equations (world frame, unit 0 heading along X at the instant evaluated; the motion does not
depend on the heading). Unknowns, for N units::

    z = (a_0x, a_0y, alpha_0, ..., a_(N-1)x, a_(N-1)y, alpha_(N-1),  F_1x, F_1y, ..., F_(N-1)x,
         F_(N-1)y,  D)

the mass-centre accelerations and angular accelerations of the units, the hitch forces (F_i acts
on unit i at its front hitch, -F_i on unit i-1 at its rear hitch) and the drive force D along
unit 0's x axis at its mass centre. Rows: force and yaw-moment balance of each unit (3N), equal
accelerations of the two points that meet at each hitch (2(N-1)), and the forward speed held,
d/dt (e_0 . v_G0) = 0, i.e. e_0 . a_G0 = -r v (1). Every function works on complex states too (no
abs, no comparisons on the state), so that Taylor coefficients can be read off by Cauchy integrals.

State y = (phi_1..phi_(N-1), v, r, dphi_1..dphi_(N-1)): articulation angles (unit i's heading
minus unit i-1's), lateral velocity and yaw rate of unit 0's mass centre, articulation rates.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

GRAVITY = 9.80665
"""Standard gravity [m/s^2] (the README's choice where the contract leaves it open)."""


# -- the tyre law, from the contract ---------------------------------------------------------


def lateral_force(tan_slip, load, stiffness, mu):
    """S = -(mu Q / pi) (sin 2 theta + 2 theta), theta = atan(K tan alpha), K = pi C / (4 mu Q)."""
    k = np.pi * stiffness / (4.0 * mu * load)
    theta = np.arctan(k * tan_slip)
    return -(mu * load / np.pi) * (np.sin(2.0 * theta) + 2.0 * theta)


def eqn1_force(tan_slip, load, stiffness, mu):
    """Eqn (1) of Sayers & Stribersky as printed (valid for K |tan alpha| <= 1), with the
    contract's sign: the force opposes the slip."""
    k = math.pi * stiffness / (4.0 * mu * load)
    ratio = 2.0 * k * tan_slip / (1.0 + k**2 * tan_slip**2)
    return -(mu * load / math.pi) * (ratio + math.asin(ratio))


def per_tyre_stiffness(law: dict, fz: float) -> float:
    """Cornering stiffness c(Fz) [N/rad] of one tyre (the three laws of the contract)."""
    kind = law["law"]
    if kind == "constant":
        return law["value_N_per_rad"]
    if kind == "quadratic":
        return law["c1_per_rad"] * fz - law["c2_per_N_rad"] * fz**2
    if kind == "sine-atan":
        return law["a3_N_per_rad"] * math.sin(2.0 * math.atan(fz / law["a4_N"]))
    raise ValueError(f"unknown cornering-stiffness law {kind!r}")


# -- the vehicle, from the file's dict --------------------------------------------------------


@dataclass(frozen=True)
class Wheel:
    """One lumped wheel: axle index, position (x, y) [m] in its unit's frame, load Q [N],
    stiffness C [N/rad] and friction mu (all n = tyres/2 tyres of the wheel together); whether
    the steer angle turns it (the contract: ``steered`` axles of unit 0, else its first axle)."""

    axle: int
    x: float
    y: float
    load: float
    stiffness: float
    mu: float
    steered: bool = False


@dataclass(frozen=True)
class Unit:
    """m [kg], I [kg m^2] about the mass centre, c = cm_x [m], h = rear hitch x [m] (or None)."""

    mass: float
    inertia: float
    c: float
    h: float | None
    wheels: tuple[Wheel, ...]


def axle_loads(units: list[dict]) -> list[list[float]]:
    """Static vertical load [N] of every axle, unit by unit from the last to the first.

    Each unit carries its weight at cm_x and the load the next unit puts on its rear hitch; it is
    supported by its axles and, where ``front_hitch_carries_load``, by its front hitch (x = 0),
    whose reaction then loads the previous unit. Two supports: force and pitch-moment balance.
    One support: it takes everything (the contract requires balance about it). Three or more:
    the axles' ``static_load_N``, the hitch (if loaded) taking the rest of the vertical force.
    """
    loads: list[list[float]] = [[] for _ in units]
    from_behind = 0.0  # the vertical load on this unit's rear hitch [N]
    for i in reversed(range(len(units))):
        unit = units[i]
        weight = unit["mass_kg"] * GRAVITY
        applied = weight + from_behind
        moment = weight * unit["cm_x_m"] + from_behind * unit.get("rear_hitch_x_m", 0.0)
        supports = [axle["x_m"] for axle in unit["axles"]]
        hitch_loaded = i > 0 and unit["front_hitch_carries_load"]
        if hitch_loaded:
            supports.append(0.0)
        if len(supports) == 1:
            reactions = [applied]
        elif len(supports) == 2:
            (x1, x2) = supports
            r2 = (moment - applied * x1) / (x2 - x1)
            reactions = [applied - r2, r2]
        else:
            given = [axle["static_load_N"] for axle in unit["axles"]]
            reactions = given + ([applied - sum(given)] if hitch_loaded else [])
        loads[i] = reactions[: len(unit["axles"])]
        from_behind = reactions[-1] if hitch_loaded else 0.0
    return loads


def vehicle_units(document: dict) -> list[Unit]:
    """The units of a vehicle file's dict (as ``tomllib`` reads it), with per-wheel parameters."""
    default_tyre = document["tyre"]
    loads = axle_loads(document["units"])
    units = []
    marked = [k for k, axle in enumerate(document["units"][0]["axles"]) if axle.get("steered", False)]
    steered_axles = set(marked or [0])
    for index, (unit, unit_loads) in enumerate(zip(document["units"], loads, strict=True)):
        wheels = []
        for k, (axle, axle_load) in enumerate(zip(unit["axles"], unit_loads, strict=True)):
            tyre = axle.get("tyre", default_tyre)
            n = axle["tyres"] // 2
            q = axle_load / 2.0
            fz = q / n
            stiffness = n * per_tyre_stiffness(tyre["cornering_stiffness"], fz)
            mu = tyre["friction"]["mu0"] - tyre["friction"]["mu1_per_N"] * fz
            for side in (1.0, -1.0):
                steered = index == 0 and k in steered_axles
                wheels.append(Wheel(k, axle["x_m"], side * axle["track_m"] / 2.0, q, stiffness, mu, steered))
        mass, inertia = unit["mass_kg"], unit["yaw_inertia_kg_m2"]
        units.append(Unit(mass, inertia, unit["cm_x_m"], unit.get("rear_hitch_x_m"), tuple(wheels)))
    return units


def read_units(path: str | Path) -> list[Unit]:
    """:func:`vehicle_units` of a vehicle file."""
    with open(path, "rb") as file:
        return vehicle_units(tomllib.load(file))


def parameter_dict(units: list[Unit]) -> dict[str, float]:
    """The values under derive/'s parameter names (README "Deriving the equations"): m_i, I_i,
    c_i, h_i, and per axle k of unit i x_i_k, w_i_k, Q_i_k, C_i_k, mu_i_k (one lumped wheel); the
    steer angle delta = 0 (straight ahead)."""
    values: dict[str, float] = {"delta": 0.0}
    for i, unit in enumerate(units):
        values |= {f"m_{i}": unit.mass, f"I_{i}": unit.inertia, f"c_{i}": unit.c}
        if unit.h is not None:
            values[f"h_{i}"] = unit.h
        for wheel in unit.wheels:
            k = wheel.axle
            values |= {f"x_{i}_{k}": wheel.x, f"Q_{i}_{k}": wheel.load}
            values |= {f"C_{i}_{k}": wheel.stiffness, f"mu_{i}_{k}": wheel.mu}
            if wheel.y > 0:
                values[f"w_{i}_{k}"] = 2.0 * wheel.y
    return values


# -- Newton-Euler ------------------------------------------------------------------------------


def _cross(a, b):
    """z component of the planar cross product."""
    return a[0] * b[1] - a[1] * b[0]


def _kinematics(units: list[Unit], speed: float, y):
    """Per unit: heading axes e_i, normals n_i, yaw rates and origin velocities (world frame)."""
    n = len(units)
    phi, v, r, dphi = y[..., : n - 1], y[..., n - 1], y[..., n], y[..., n + 1 :]
    zero = np.zeros(y.shape[:-1], dtype=np.result_type(y.dtype, float))
    heading, rate = [zero], [r + zero]
    for i in range(1, n):
        heading.append(heading[-1] + phi[..., i - 1])
        rate.append(rate[-1] + dphi[..., i - 1])
    e = [(np.cos(psi), np.sin(psi)) for psi in heading]
    nrm = [(-s, c) for c, s in e]
    # Velocity of each unit's origin (unit 0: its mass centre; later: the front hitch).
    origin_velocity = [(speed + zero, v + zero)]
    for i in range(1, n):
        h = units[i - 1].h
        vx, vy = origin_velocity[-1]
        origin_velocity.append((vx + rate[i - 1] * h * nrm[i - 1][0], vy + rate[i - 1] * h * nrm[i - 1][1]))
    return e, nrm, rate, origin_velocity


def _wheel_velocity(wheel, e, nrm, rate, origin):
    """(longitudinal, lateral) velocity [m/s] of a wheel point in its unit's frame."""
    (ex, ey), (nx, ny), (ox, oy) = e, nrm, origin
    wx = ox + rate * (wheel.x * nx - wheel.y * ex)
    wy = oy + rate * (wheel.x * ny - wheel.y * ey)
    return ex * wx + ey * wy, nx * wx + ny * wy


def wheel_velocities(units: list[Unit], speed: float, y) -> np.ndarray:
    """(..., n_wheels, 2): every wheel's (longitudinal, lateral) velocity [m/s] in its unit frame."""
    y = np.asarray(y)
    e, nrm, rate, origin = _kinematics(units, speed, y)
    out = [
        _wheel_velocity(wheel, e[i], nrm[i], rate[i], origin[i])
        for i, unit in enumerate(units)
        for wheel in unit.wheels
    ]
    return np.stack([np.stack(pair, axis=-1) for pair in out], axis=-2)


def newton_euler(units: list[Unit], speed: float, y, steer=0.0):
    """z (..., 5N - 1) of the module docstring at states y (..., 2N); also the tyre forces.

    ``steer`` [rad] turns the steered wheels: their slip is the angle of their velocity in the
    wheel's frame (turned by ``steer`` from the unit's), their force stays along the unit's
    normal (the contract's small-angle convention). Returns (z, forces) with forces
    (..., n_wheels) [N] in unit-by-unit, wheel order.
    """
    y = np.asarray(y)
    n = len(units)
    batch = y.shape[:-1]
    v, r = y[..., n - 1], y[..., n]
    dtype = np.result_type(y.dtype, float)
    zero = np.zeros(batch, dtype=dtype)
    e, nrm, rate, origin_velocity = _kinematics(units, speed, y)
    size = 5 * n - 1
    matrix = np.zeros((*batch, size, size), dtype=dtype)
    rhs = np.zeros((*batch, size), dtype=dtype)
    forces = []
    hitch_column = 3 * n  # F_i at columns 3n + 2(i - 1), +1
    drive_column = size - 1
    for i, unit in enumerate(units):
        row = 3 * i
        (ex, ey), (nx, ny) = e[i], nrm[i]
        # Tyre forces along n_i and their moments about the mass centre: (x - c) S.
        total = moment = zero
        for wheel in unit.wheels:
            longitudinal, lateral = _wheel_velocity(wheel, e[i], nrm[i], rate[i], origin_velocity[i])
            if wheel.steered:  # the velocity in the wheel's frame, turned by steer
                c, sn = np.cos(steer), np.sin(steer)
                longitudinal, lateral = c * longitudinal + sn * lateral, c * lateral - sn * longitudinal
            s = lateral_force(lateral / longitudinal, wheel.load, wheel.stiffness, wheel.mu)
            forces.append(s)
            total = total + s
            moment = moment + (wheel.x - unit.c) * s
        matrix[..., row, row] = unit.mass
        matrix[..., row + 1, row + 1] = unit.mass
        matrix[..., row + 2, row + 2] = unit.inertia
        rhs[..., row], rhs[..., row + 1], rhs[..., row + 2] = total * nx, total * ny, moment
        if i > 0:  # +F_i at the front hitch, lever (0 - c) e_i from the mass centre
            col = hitch_column + 2 * (i - 1)
            lever = (-unit.c * ex, -unit.c * ey)
            matrix[..., row, col] = -1.0
            matrix[..., row + 1, col + 1] = -1.0
            matrix[..., row + 2, col] = lever[1]  # -(lever x F): -(lx Fy - ly Fx)
            matrix[..., row + 2, col + 1] = -lever[0]
        if i < n - 1:  # -F_(i+1) at the rear hitch, lever (h - c) e_i
            col = hitch_column + 2 * i
            lever = ((unit.h - unit.c) * ex, (unit.h - unit.c) * ey)
            matrix[..., row, col] = 1.0
            matrix[..., row + 1, col + 1] = 1.0
            matrix[..., row + 2, col] = -lever[1]  # +(lever x F)
            matrix[..., row + 2, col + 1] = lever[0]
        if i == 0:  # D e_0 at the mass centre: no moment
            matrix[..., row, drive_column] = -ex
            matrix[..., row + 1, drive_column] = -ey
    for i in range(1, n):
        # a_G(i-1) + alpha_(i-1) k x rho1 - w_(i-1)^2 rho1 = a_Gi + alpha_i k x rho2 - w_i^2 rho2
        row = 3 * n + 2 * (i - 1)
        front, rear = units[i - 1], units[i]
        rho1 = ((front.h - front.c) * e[i - 1][0], (front.h - front.c) * e[i - 1][1])
        rho2 = (-rear.c * e[i][0], -rear.c * e[i][1])
        a, b = 3 * (i - 1), 3 * i
        for j in (0, 1):
            matrix[..., row + j, a + j] = 1.0
            matrix[..., row + j, b + j] = -1.0
        matrix[..., row, a + 2], matrix[..., row + 1, a + 2] = -rho1[1], rho1[0]
        matrix[..., row, b + 2], matrix[..., row + 1, b + 2] = rho2[1], -rho2[0]
        for j in (0, 1):
            rhs[..., row + j] = rate[i - 1] ** 2 * rho1[j] - rate[i] ** 2 * rho2[j]
    # Forward speed: e_0 . a_G0 = -r v (e_0 = (1, 0) at heading 0).
    matrix[..., size - 1, 0] = 1.0
    rhs[..., size - 1] = -r * v
    z = np.linalg.solve(matrix, rhs[..., None])[..., 0]
    return z, np.stack(forces, axis=-1)


def state_derivative(units: list[Unit], speed: float, y, steer=0.0):
    """y' (..., 2N) at states y (..., 2N): (dphi, v', r', dphi') from :func:`newton_euler`."""
    y = np.asarray(y)
    n = len(units)
    z, _ = newton_euler(units, speed, y, steer)
    alpha = z[..., 2 : 3 * n : 3]
    # v = n_0 . v_G0, so v' = n_0 . a_G0 - r (e_0 . v_G0) = a_0y - r V at heading 0.
    v_rate = z[..., 1] - y[..., n] * speed
    return np.concatenate(
        [y[..., n + 1 :], v_rate[..., None], alpha[..., :1], alpha[..., 1:] - alpha[..., :-1]], axis=-1
    )


def trajectory(units: list[Unit], speed: float, y0, times) -> np.ndarray:
    """The motion from y0 sampled at ``times`` [s], shape (len(times), n): SciPy's DOP853 at
    rtol 1e-11, atol 1e-13 on :func:`state_derivative` (the reference the engines are held to)."""
    solution = solve_ivp(
        lambda t, y: state_derivative(units, speed, y),
        (0.0, float(times[-1])),
        y0,
        method="DOP853",
        rtol=1e-11,
        atol=1e-13,
        t_eval=times,
    )
    return solution.y.T


def drive_force(units: list[Unit], speed: float, y):
    """The drive force D [N] holding unit 0's forward speed at V, at states y (..., 2N)."""
    return newton_euler(units, speed, y)[0][..., -1]


# -- the Hopf normal form of this model, numerically -----------------------------------------
#
# Taylor coefficients by Cauchy integrals: f is analytic near y = 0, so the coefficient of
# s_1^k_1 ... s_m^k_m in f(s_1 x_1 + ... + s_m x_m) is the mean of f(...) s^-k over a torus
# |s_j| = rho_j (the trapezoidal rule on a torus, exact up to aliasing from degree |k| + n_grid
# and rounding). That coefficient is D^d f[x_1^k_1, ..., x_m^k_m] / (k_1! ... k_m!).


def jacobian(units: list[Unit], speed: float) -> np.ndarray:
    """A = df/dy at y = 0 by the complex step (exact to rounding: f(i h e_j) = i h A e_j + O(h^3))."""
    n_states = 2 * len(units)
    step = 1e-30
    return np.imag(state_derivative(units, speed, 1j * step * np.eye(n_states))).T / step


def spectral_abscissa(units: list[Unit], speed: float) -> float:
    return float(np.max(np.linalg.eigvals(jacobian(units, speed)).real))


def critical_speed(units: list[Unit], speeds) -> float:
    """The first speed on the grid ``speeds`` past which the straight line is unstable, refined
    by Brent's method to 1e-12 m/s."""
    from scipy.optimize import brentq

    values = [spectral_abscissa(units, v) for v in speeds]
    for (v0, s0), (v1, s1) in zip(
        zip(speeds, values, strict=True), zip(speeds[1:], values[1:], strict=True), strict=False
    ):
        if s0 < 0 <= s1:
            return brentq(lambda v: spectral_abscissa(units, v), v0, v1, xtol=1e-12, rtol=1e-15)
    raise ValueError("no loss of stability on the grid")


def form_value(units: list[Unit], speed: float, vectors, powers, *, radius=0.04, n_grid=32):
    """D^d f[x_1^k_1, ..., x_m^k_m] at y = 0, d = sum k_j, by a Cauchy integral on a torus.

    ``vectors`` (m, n_states) complex, ``powers`` (m,) the k_j. Each circle's radius is
    ``radius / |x_j|``, so every sampled state has |y| <= m * radius.
    """
    vectors = np.asarray(vectors, dtype=complex)
    radii = radius / np.linalg.norm(vectors, axis=1)
    roots = np.exp(2j * np.pi * np.arange(n_grid) / n_grid)
    grids = np.meshgrid(*([roots] * len(vectors)), indexing="ij")
    s = np.stack([g.ravel() for g in grids], axis=-1) * radii  # (n_grid^m, m)
    values = state_derivative(units, speed, s @ vectors)
    weights = np.prod(s ** -np.asarray(powers), axis=-1)
    coefficient = np.mean(values * weights[:, None], axis=0)
    return coefficient * np.prod([math.factorial(k) for k in powers])


@dataclass(frozen=True)
class NormalForm:
    """Critical speed V_c [m/s], omega [rad/s], d sigma / dV [1/m], K3, K5 [1/s], q (|q| = 1)."""

    speed: float
    omega: float
    growth_slope: float
    K3: float
    K5: float
    q: np.ndarray


def hopf_normal_form(units: list[Unit], speeds) -> NormalForm:
    """K3 = Re c1 and K5 = Re c2 of z' = i omega z + c1 z|z|^2 + c2 z|z|^4 on the centre manifold
    y = z q + conj(z q) + h30 z^3/6 + h21 z^2 conj(z)/2 + ... (Kuznetsov's normalization: A q =
    i omega q, conj(p).q = 1, |q| = 1, conj(p).h21 = 0), derived here from the invariance
    equation order by order (quadratic and quartic terms vanish: f is odd):

        z^2 conj z:  (i omega - A) h21 = C(q, q, conj q) - 2 c1 q   ->  c1 = conj(p).C(q,q,conj q) / 2
        z^3:         (3 i omega - A) h30 = C(q, q, q)
        z^3 conj z^2: 12 c2 = conj(p).[E(q,q,q,conj q,conj q) + C(conj q, conj q, h30)
                                + 6 C(q, conj q, h21) + 3 C(q, q, conj h21)]

    with C = D^3 f, E = D^5 f at y = 0, V = V_c, each from :func:`form_value`.
    """
    speed = critical_speed(units, speeds)
    a = jacobian(units, speed)
    values, right = np.linalg.eig(a)
    k = min((j for j in range(len(values)) if values[j].imag > 0), key=lambda j: abs(values[j].real))
    omega = values[k].imag
    q = right[:, k] / np.linalg.norm(right[:, k])
    # p: conj(p) is the left eigenvector for i omega: conj(p)^T A = i omega conj(p)^T.
    left_values, left = np.linalg.eig(a.T)
    w = left[:, int(np.argmin(np.abs(left_values - values[k])))]  # w^T A = i omega w^T
    w = w / (w @ q)  # w = conj(p), w . q = 1
    qb = np.conj(q)
    c_qqqb = form_value(units, speed, [q, qb], [2, 1])
    c1 = 0.5 * (w @ c_qqqb)
    n = len(q)
    identity = np.eye(n)
    h30 = np.linalg.solve(3j * omega * identity - a, form_value(units, speed, [q], [3]))
    # h21: the singular system restricted by w . h21 = 0, solved as least squares on the stack.
    stacked = np.vstack([1j * omega * identity - a, w[None, :]])
    h21 = np.linalg.lstsq(stacked, np.concatenate([c_qqqb - 2 * c1 * q, [0.0]]), rcond=None)[0]
    total = (
        form_value(units, speed, [q, qb], [3, 2])
        + form_value(units, speed, [qb, h30], [2, 1])
        + 6 * form_value(units, speed, [q, qb, h21], [1, 1, 1])
        + 3 * form_value(units, speed, [q, np.conj(h21)], [2, 1])
    )
    c2 = (w @ total) / 12
    # d sigma / dV by a central difference of the critical eigenvalue's real part.
    dv = 1e-4
    slope = (spectral_abscissa(units, speed + dv) - spectral_abscissa(units, speed - dv)) / (2 * dv)
    return NormalForm(speed, float(omega), float(slope), float(c1.real), float(c2.real), q)


def mass_centre_lateral_accelerations(units: list[Unit], speed: float, y, steer=0.0):
    """(..., N) [m/s^2]: each unit's mass-centre acceleration along its own normal n_i, from the
    Newton-Euler solution (world frame with unit 0 heading along X at the instant)."""
    y = np.asarray(y)
    z, _ = newton_euler(units, speed, y, steer)
    e, nrm, _, _ = _kinematics(units, speed, y)
    return np.stack(
        [z[..., 3 * i] * nrm[i][0] + z[..., 3 * i + 1] * nrm[i][1] for i in range(len(units))], axis=-1
    )
