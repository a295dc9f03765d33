"""Where a chain's units go: poses and lateral accelerations from the common state and its rate.

For engines whose state is the paper's y = (phi_1..phi_{N-1}, v, r, dphi_1..dphi_{N-1}) (native),
the units' poses and accelerations follow from the chain's kinematics. With Phi_i = phi_1 + ... +
phi_i, unit i's heading is psi_i = psi_0 + Phi_i and its absolute yaw rate omega_i = r + dphi_1 +
... + dphi_i; e_x^i = (cos psi_i, sin psi_i), e_y^i = (-sin psi_i, cos psi_i) in the road frame.
Unit 0's origin O_0 is its mass centre; a coupled unit's origin is its front hitch,
O_i = O_(i-1) + h_(i-1) e_x^(i-1) (h the rear hitch x of the unit in front). A point at x on unit
i's centreline (from O_i) is accelerated by

    a(P) = v' e_y^0 + V omega_0 e_y^0 - v omega_0 e_x^0                (unit 0's mass centre)
           + sum_(j<i) h_j (omega_j' e_y^j - omega_j^2 e_x^j) + x (omega_i' e_y^i - omega_i^2 e_x^i)

(unit 0's mass centre moves at V e_x^0 + v e_y^0 with V constant); its lateral acceleration is
a(P) . e_y^i.
"""

from __future__ import annotations

import numpy as np
from combistab.derive import yaw_rate_rows

from ._engine import Motion


def chain_motion(vehicle, speed: float, states, rates, unit0_pose, steer_angles) -> Motion:
    """The :class:`~._engine.Motion` of a run of ``vehicle`` at ``speed`` [m/s].

    ``states``, ``rates``: (n_t, 2N) y and y' at the samples; ``unit0_pose``: (n_t, 3) unit 0's
    (psi [rad], X [m], Y [m]); ``steer_angles``: (n_t,) delta [rad].
    """
    states, rates = np.asarray(states, dtype=float), np.asarray(rates, dtype=float)
    n_units, n_t = len(vehicle.units), len(states)
    joints = n_units - 1
    v, r = states[:, joints], states[:, joints + 1]
    v_rate = rates[:, joints]
    psi0 = np.asarray(unit0_pose, dtype=float)[:, 0]
    articulation = np.cumsum(np.column_stack([np.zeros(n_t), states[:, :joints]]), axis=1)  # Phi_i
    headings = psi0[:, None] + articulation  # (n_t, N)
    yaw = yaw_rate_rows(n_units)  # omega_i = r + dphi_1 + ... + dphi_i, as rows over y
    omega, omega_rate = states @ yaw.T, rates @ yaw.T
    ex = np.stack([np.cos(headings), np.sin(headings)], axis=-1)  # (n_t, N, 2)
    ey = np.stack([-np.sin(headings), np.cos(headings)], axis=-1)

    origin = np.asarray(unit0_pose, dtype=float)[:, 1:3].copy()
    acceleration = (v_rate + speed * r)[:, None] * ey[:, 0] - (v * r)[:, None] * ex[:, 0]
    poses = np.zeros((n_t, n_units, 3))
    cm_lateral = np.zeros((n_t, n_units))
    axle_lateral = []
    for i, unit in enumerate(vehicle.units):
        frame = (ex[:, i], ey[:, i], omega[:, i, None], omega_rate[:, i, None])
        centre, cm_lateral[:, i] = _point(origin, acceleration, frame, unit.cm_x_m)
        poses[:, i, :2], poses[:, i, 2] = centre, headings[:, i]
        axle_lateral += [_point(origin, acceleration, frame, axle.x_m)[1] for axle in unit.axles]
        if unit.rear_hitch_x_m is not None:  # on to the next unit's origin, its front hitch
            origin, acceleration = _moved(origin, acceleration, frame, unit.rear_hitch_x_m)
    axles = np.column_stack(axle_lateral) if axle_lateral else np.zeros((n_t, 0))
    return Motion(
        poses=poses,
        cm_lateral_acceleration=cm_lateral,
        axle_lateral_acceleration=axles,
        steer_angle=np.asarray(steer_angles, dtype=float).copy(),
    )


def _moved(origin, acceleration, frame, x: float):
    """(position (n_t, 2), acceleration (n_t, 2)) of the point at x along a unit's centreline, from
    its origin's; ``frame`` = (e_x, e_y, omega, omega') of the unit over the samples."""
    ex, ey, omega, omega_rate = frame
    return origin + x * ex, acceleration + x * (omega_rate * ey - omega**2 * ex)


def _point(origin, acceleration, frame, x: float):
    """(position (n_t, 2), lateral acceleration along the unit's e_y (n_t,)) of the point at x."""
    where, acc = _moved(origin, acceleration, frame, x)
    return where, np.einsum("tk,tk->t", acc, frame[1])
