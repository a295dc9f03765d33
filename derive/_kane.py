"""Kane's equations of a :class:`~._model.MultibodyModel` with SymPy's ``physics.mechanics``.

Equation form (state order at the top, as the paper's eqns (3)-(6))::

    y  = (phi_1..phi_{N-1}, v, r, dphi_1..dphi_{N-1})
    q' = dphi                                         (kinematical equations)
    M(q) u' = F0(q, u) + G(q) S,  u = (v, r, dphi)    (dynamical equations)
    S_k = tyre law of tan(alpha_k),  tan(alpha_k) = (vel(P_k) . b_y) / (vel(P_k) . b_x)

with V entering through the constraint vel(A0) = V a1 + v a2 of the first body's mass centre.
The tyre forces are kept as the separate vector S: F0 holds the inertial terms, G the generalized
active force per unit tyre force, so the full equations and the truncated ones share one
derivation. The drive force that holds V does no work in the independent speeds (its partial
velocities are zero), so it does not appear.
"""

from __future__ import annotations

from dataclasses import dataclass

import sympy
from sympy.physics import mechanics as me

from ._model import MultibodyModel, Tyre


@dataclass(frozen=True)
class KaneEquations:
    """The dynamical equations of a model; see the module docstring for the form.

    Attributes
    ----------
    coordinates, speeds : tuple of sympy.Symbol
        q = (phi_1..) and u = (v, r, dphi_1..); states = coordinates + speeds.
    speed : sympy.Expr
        The forward speed V (a parameter).
    mass_matrix : sympy.Matrix, shape (n_u, n_u)
    forcing : sympy.Matrix, shape (n_u, 1)
        F0, without tyre forces.
    tyre_gains : sympy.Matrix, shape (n_u, n_tyres)
        G; column k is the generalized force of a unit force of tyre k.
    slip_numerators, slip_denominators : tuple of sympy.Expr
        Lateral and longitudinal velocity of each tyre's point in its body frame.
    tyres : tuple of Tyre
    drive_force : sympy.Expr
        The longitudinal force D [N] at the first body's mass centre that holds the forward
        speed, from the momentum balance of the whole chain along a1:
        D = sum_i m_i a_Gi . a1 - sum_k S_k (b_k . a1), in terms of the states, the speed
        derivatives ``accelerations`` (u') and the tyre forces ``tyre_forces_symbols`` (S).
    """

    coordinates: tuple[sympy.Symbol, ...]
    speeds: tuple[sympy.Symbol, ...]
    speed: sympy.Expr
    mass_matrix: sympy.Matrix
    forcing: sympy.Matrix
    tyre_gains: sympy.Matrix
    slip_numerators: tuple[sympy.Expr, ...]
    slip_denominators: tuple[sympy.Expr, ...]
    tyres: tuple[Tyre, ...]
    parameters: tuple[sympy.Symbol, ...]
    drive_force: sympy.Expr
    accelerations: tuple[sympy.Symbol, ...]
    tyre_forces_symbols: tuple[sympy.Symbol, ...]

    @property
    def states(self) -> tuple[sympy.Symbol, ...]:
        return (*self.coordinates, *self.speeds)

    def slip_tangents(self) -> list[sympy.Expr]:
        """tan(alpha_k - delta_k) of every tyre (:func:`steered_slip_tangent`)."""
        return [
            steered_slip_tangent(num, den, tyre.steer)
            for tyre, num, den in zip(self.tyres, self.slip_numerators, self.slip_denominators, strict=True)
        ]

    def tyre_forces(self) -> list[sympy.Expr]:
        """The full nonlinear tyre forces S_k(y) as SymPy expressions."""
        return [
            tyre.model.lateral_force(t, tyre.load, tyre.cornering_stiffness, tyre.friction)
            for tyre, t in zip(self.tyres, self.slip_tangents(), strict=True)
        ]


def steered_slip_tangent(numerator, denominator, steer) -> sympy.Expr:
    """tan(alpha - delta) of a wheel moving at (u_x, u_y) = (``denominator``, ``numerator``) in its
    body's frame with steer angle delta = ``steer``: its velocity's lateral over longitudinal
    component in the wheel's own frame, (u_y cos d - u_x sin d) / (u_x cos d + u_y sin d);
    u_y / u_x for an unsteered wheel (``steer`` 0)."""
    steer = sympy.sympify(steer)
    if steer == 0:
        return numerator / denominator
    c, s = sympy.cos(steer), sympy.sin(steer)
    return (numerator * c - denominator * s) / (denominator * c + numerator * s)


def form_kane_equations(model: MultibodyModel) -> KaneEquations:
    """Kane's equations of ``model`` (SymPy KanesMethod); see the module docstring."""
    model.check()
    t = me.dynamicsymbols._t
    n_bodies = len(model.bodies)
    # Time-dependent twins of the plain state symbols, as KanesMethod needs them.
    plain = model.states
    timed = {s: sympy.Function(s.name)(t) for s in plain}
    q = [timed[s] for s in model.coordinates]
    u = [timed[s] for s in model.speeds]
    v, r = u[0], u[1]

    inertial = me.ReferenceFrame("N")
    frames = [me.ReferenceFrame(f"F{i}") for i in range(n_bodies)]
    origins: list[me.Point] = []
    rigid_bodies = []
    # The heading psi (psi' = r) is ignorable: it orients the first body but drops out of M and
    # F. It is passed to KanesMethod only so that a chain of one body still has a coordinate.
    heading = sympy.Function("psi")(t)
    frames[0].orient_axis(inertial, inertial.z, heading)
    frames[0].set_ang_vel(inertial, r * frames[0].z)
    for i, body in enumerate(model.bodies):
        frame = frames[i]
        if i == 0:
            origin = me.Point(f"{body.name}_origin")
            origin.set_vel(inertial, model.forward_speed * frame.x + v * frame.y)
            mass_centre = origin
        else:
            parent_frame, parent_origin = frames[i - 1], origins[i - 1]
            frame.orient_axis(parent_frame, parent_frame.z, q[i - 1])
            frame.set_ang_vel(parent_frame, u[i + 1] * parent_frame.z)
            origin = parent_origin.locatenew(f"{body.name}_origin", body.joint_x * parent_frame.x)
            origin.v2pt_theory(parent_origin, inertial, parent_frame)
            mass_centre = origin.locatenew(f"{body.name}_cm", body.cm_x * frame.x)
            mass_centre.v2pt_theory(origin, inertial, frame)
        origins.append(origin)
        inertia = (me.inertia(frame, 0, 0, body.yaw_inertia), mass_centre)
        rigid_bodies.append(me.RigidBody(body.name, mass_centre, frame, body.mass, inertia))

    # Momentum of the whole chain along a1 (hitch forces are internal): the drive force.
    heading_axis = frames[0].x
    inertial_part = sum(b.mass * b.masscenter.acc(inertial).dot(heading_axis) for b in rigid_bodies)
    index = {body.name: i for i, body in enumerate(model.bodies)}
    unit_forces = [sympy.Symbol(f"_S{k}") for k in range(len(model.tyres))]
    loads = []
    numerators, denominators = [], []
    for k, tyre in enumerate(model.tyres):
        point = model.points[tyre.point]
        i = index[point.body]
        frame, origin = frames[i], origins[i]
        location = origin.locatenew(point.name, point.x * frame.x + point.y * frame.y)
        velocity = location.v2pt_theory(origin, inertial, frame)
        numerators.append(velocity.dot(frame.y))
        denominators.append(velocity.dot(frame.x))
        loads.append((location, unit_forces[k] * frame.y))
        inertial_part -= unit_forces[k] * frame.y.dot(heading_axis)

    kinematics = [heading.diff(t) - r] + [qi.diff(t) - ui for qi, ui in zip(q, u[2:], strict=True)]
    kane = me.KanesMethod(inertial, q_ind=[heading, *q], u_ind=u, kd_eqs=kinematics)
    kane.kanes_equations(rigid_bodies, loads)
    to_plain = {timed[s]: s for s in plain}

    def plain_form(expr):
        return sympy.sympify(expr).subs(to_plain)

    forcing_all = kane.forcing.applyfunc(plain_form)
    if heading in forcing_all.atoms(sympy.Function) | kane.mass_matrix.atoms(sympy.Function):
        raise AssertionError("the heading appears in the equations: they are not invariant under yaw")
    gains = forcing_all.jacobian(unit_forces)
    forcing = (forcing_all - gains * sympy.Matrix(unit_forces)).applyfunc(sympy.expand)
    rates = [sympy.Symbol(f"_du{j}") for j in range(len(u))]
    to_rates = {ui.diff(t): rj for ui, rj in zip(u, rates, strict=True)}
    to_rates |= {qi.diff(t): timed[s] for qi, s in zip(q, model.speeds[2:], strict=True)}
    drive_force = sympy.sympify(inertial_part).subs(to_rates).subs(heading.diff(t), timed[model.yaw_rate])
    drive_force = plain_form(drive_force)
    return KaneEquations(
        coordinates=model.coordinates,
        speeds=model.speeds,
        speed=model.forward_speed,
        mass_matrix=kane.mass_matrix.applyfunc(plain_form),
        forcing=forcing,
        tyre_gains=gains,
        slip_numerators=tuple(plain_form(e) for e in numerators),
        slip_denominators=tuple(plain_form(e) for e in denominators),
        tyres=tuple(model.tyres),
        parameters=model.parameters(),
        drive_force=drive_force,
        accelerations=tuple(rates),
        tyre_forces_symbols=tuple(unit_forces),
    )
