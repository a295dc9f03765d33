"""Describing a planar multibody vehicle, in the spirit of AUTOSIM's commands.

AUTOSIM describes the tractor-semitrailer of the paper (its appendix) with ``add-body``,
``add-point``, ``add-tire`` and ``add-constraint``; :class:`MultibodyModel` offers the same four
verbs for planar vehicles whose bodies form a chain of yaw joints:

- :meth:`~MultibodyModel.add_body`: the first body moves in the road plane (lateral velocity v,
  yaw rate r); every later body hangs on a vertical-axis revolute joint at ``joint_x`` on its
  parent's x axis, with joint coordinate phi_i (its yaw relative to the parent) and rate dphi_i;
- :meth:`~MultibodyModel.add_point`: a point fixed in a body, in the body's frame;
- :meth:`~MultibodyModel.add_tyre`: a lateral tyre force at a point, along the body's y axis, from
  the tan of the point's slip angle through a registered tyre model;
- :meth:`~MultibodyModel.set_forward_speed`: the constraint ``dot(a1, vel(A0)) = V`` on the first
  body's mass centre, which eliminates its forward speed (V becomes a parameter).

Everything is symbolic: masses, lengths and tyre parameters are SymPy expressions (usually plain
symbols), and numbers are substituted only when the equations are evaluated.

Examples
--------
The paper's tractor-semitrailer (its appendix), every parameter a symbol:

>>> import sympy
>>> from combistab.derive import form_kane_equations, truncate
>>> m0, m1, I0, I1, h, c, V, w = sympy.symbols("m_0 m_1 I_0 I_1 h_0 c_1 V w")
>>> model = MultibodyModel("tractor-semitrailer")
>>> tractor = model.add_body("tractor", mass=m0, yaw_inertia=I0)
>>> trailer = model.add_body("semitrailer", parent="tractor", joint_x=h, cm_x=c, mass=m1, yaw_inertia=I1)
>>> for k, (body, x) in enumerate([("tractor", "c_0"), ("tractor", "c_2"), ("semitrailer", "c_3")]):
...     for side in (1, -1):
...         name = f"P{2 * k + (side < 0) + 1}"
...         point = model.add_point(name, body=body, x=-sympy.Symbol(x), y=side * w / 2)
...         q, c, mu = sympy.symbols(f"Q_{k} C_{k} mu_{k}")
...         tyre = model.add_tyre(name, load=q, cornering_stiffness=c, friction=mu)
>>> model.set_forward_speed(V)
>>> [str(s) for s in model.states]
['phi_1', 'v', 'r', 'dphi_1']
>>> equations = form_kane_equations(model)
>>> equations.mass_matrix.shape, equations.tyre_gains.shape
((3, 3), (3, 6))
>>> [len(row.terms) for row in truncate(equations, 3).rows]
[1, 24, 24, 24]
"""

from __future__ import annotations

from dataclasses import dataclass, field

import sympy
from combistab.engines import TyreModel, tyre_model

Expr = sympy.Expr


@dataclass(frozen=True)
class Body:
    """A rigid body moving in the road plane.

    ``parent`` is None for the first body. ``joint_x`` is where the joint sits on the parent's x
    axis, measured from the parent's origin; a body's origin is its joint point (the first body's
    origin is its mass centre), and its mass centre lies at ``cm_x`` on its own x axis.
    ``angle`` and ``rate`` are the joint coordinate and speed (None for the first body).
    """

    name: str
    mass: Expr = field(repr=False)
    yaw_inertia: Expr = field(repr=False)
    parent: str | None = field(default=None, repr=False)
    joint_x: Expr = field(default=sympy.Integer(0), repr=False)
    cm_x: Expr = field(default=sympy.Integer(0), repr=False)
    angle: sympy.Symbol | None = field(default=None, repr=False)
    rate: sympy.Symbol | None = field(default=None, repr=False)


@dataclass(frozen=True)
class Point:
    """A point fixed in ``body`` at (x, y) in the body's frame [m]."""

    name: str
    body: str
    x: Expr
    y: Expr


@dataclass(frozen=True)
class Tyre:
    """A lateral tyre force at a point: load Q [N], cornering stiffness C [N/rad], friction mu;
    ``steer`` the wheel's steer angle delta [rad] (0 for a wheel that is not steered): its slip
    angle is alpha - delta, its force still along the body's y axis (see
    :func:`~._kane.steered_slip_tangent`)."""

    point: str
    load: Expr
    cornering_stiffness: Expr
    friction: Expr
    model: TyreModel = field(repr=False)
    steer: Expr = sympy.Integer(0)


class MultibodyModel:
    """A planar chain of bodies with points, tyres and the forward-speed constraint.

    See the module docstring for the verbs and a worked example.
    """

    def __init__(self, name: str):
        self.name = name
        self.bodies: list[Body] = []
        self.points: dict[str, Point] = {}
        self.tyres: list[Tyre] = []
        self.forward_speed: Expr | None = None
        self.lateral_velocity = sympy.Symbol("v")
        self.yaw_rate = sympy.Symbol("r")

    def _body(self, name: str) -> Body:
        for body in self.bodies:
            if body.name == name:
                return body
        raise ValueError(f"Invalid body {name!r}. Valid names: {[b.name for b in self.bodies]}")

    def add_body(
        self,
        name: str,
        *,
        mass: Expr,
        yaw_inertia: Expr,
        parent: str | None = None,
        joint_x: Expr = 0,
        cm_x: Expr = 0,
    ) -> Body:
        """Add a body; the first has no parent, every later one is jointed to the previous one."""
        if any(b.name == name for b in self.bodies):
            raise ValueError(f"a body named {name!r} exists already")
        if not self.bodies:
            if parent is not None:
                raise ValueError("the first body moves freely in the plane: it has no parent")
            body = Body(name, sympy.sympify(mass), sympy.sympify(yaw_inertia))
        else:
            if parent != self.bodies[-1].name:
                raise ValueError(f"body {name!r} must be jointed to the last body, {self.bodies[-1].name!r}")
            i = len(self.bodies)
            body = Body(
                name,
                sympy.sympify(mass),
                sympy.sympify(yaw_inertia),
                parent=parent,
                joint_x=sympy.sympify(joint_x),
                cm_x=sympy.sympify(cm_x),
                angle=sympy.Symbol(f"phi_{i}"),
                rate=sympy.Symbol(f"dphi_{i}"),
            )
        self.bodies.append(body)
        return body

    def add_point(self, name: str, *, body: str, x: Expr, y: Expr) -> Point:
        """Add a point fixed in ``body`` at (x, y) of its frame."""
        self._body(body)
        if name in self.points:
            raise ValueError(f"a point named {name!r} exists already")
        point = Point(name, body, sympy.sympify(x), sympy.sympify(y))
        self.points[name] = point
        return point

    def add_tyre(
        self,
        point: str,
        *,
        load: Expr,
        cornering_stiffness: Expr,
        friction: Expr,
        model: str = "schallamach-turner",
        steer: Expr = 0,
    ) -> Tyre:
        """Add a tyre at ``point``; its force acts along the point's body y axis; ``steer`` is its
        steer angle (a symbol for a steered wheel, an input of the generated equations)."""
        if point not in self.points:
            raise ValueError(f"Invalid point {point!r}. Valid names: {sorted(self.points)}")
        tyre = Tyre(
            point,
            sympy.sympify(load),
            sympy.sympify(cornering_stiffness),
            sympy.sympify(friction),
            tyre_model(model),
            sympy.sympify(steer),
        )
        self.tyres.append(tyre)
        return tyre

    def set_forward_speed(self, speed: Expr) -> None:
        """The constraint dot(a1, vel(A0)) = speed on the first body's mass centre."""
        self.forward_speed = sympy.sympify(speed)

    # -- derived ---------------------------------------------------------------------------
    @property
    def coordinates(self) -> tuple[sympy.Symbol, ...]:
        """Joint angles phi_1..phi_{N-1} [rad]."""
        return tuple(b.angle for b in self.bodies[1:])

    @property
    def speeds(self) -> tuple[sympy.Symbol, ...]:
        """Independent speeds: v [m/s], r [rad/s], dphi_1..dphi_{N-1} [rad/s]."""
        return (self.lateral_velocity, self.yaw_rate, *(b.rate for b in self.bodies[1:]))

    @property
    def states(self) -> tuple[sympy.Symbol, ...]:
        """y = (phi_1..phi_{N-1}, v, r, dphi_1..dphi_{N-1}), the paper's state order."""
        return (*self.coordinates, *self.speeds)

    def parameters(self) -> tuple[sympy.Symbol, ...]:
        """Every parameter symbol of the model (not V, not the states), sorted by name."""
        symbols: set[sympy.Symbol] = set()
        for body in self.bodies:
            for expr in (body.mass, body.yaw_inertia, body.joint_x, body.cm_x):
                symbols |= expr.free_symbols
        for point in self.points.values():
            symbols |= point.x.free_symbols | point.y.free_symbols
        for tyre in self.tyres:
            symbols |= (
                tyre.load.free_symbols
                | tyre.cornering_stiffness.free_symbols
                | tyre.friction.free_symbols
                | tyre.steer.free_symbols
            )
        symbols -= set(self.states)
        if self.forward_speed is not None:
            symbols -= self.forward_speed.free_symbols
        return tuple(sorted(symbols, key=lambda s: s.name))

    def check(self) -> None:
        """Raise ValueError unless the model can form equations (bodies, constraint)."""
        problems = []
        if not self.bodies:
            problems.append("no body: add_body() first")
        if self.forward_speed is None:
            problems.append("no forward-speed constraint: call set_forward_speed(V)")
        if problems:
            raise ValueError(f"model {self.name!r} is incomplete: " + "; ".join(problems))
