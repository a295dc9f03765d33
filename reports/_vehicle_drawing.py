"""The vehicle's top view in a rerun recording: each unit to scale, its hitches, drawbars, wheels
and lateral tyre forces, moving with the run.

A vehicle file has axles, hitches and a mass centre, not body lengths, so each unit is drawn from
its geometry (unit frame, x forward, m):

- the **body** is a box :data:`UNIT_WIDTH_M` wide over the unit's axles (plus
  :data:`WHEEL_CLEARANCE_M`, a wheel's half diameter, ahead and behind) and its mass centre. A
  coupled unit whose front hitch carries load (a semitrailer on its kingpin, a caravan) starts at
  that hitch; a unit whose rear hitch lies behind its axles (a car, a truck, a semitrailer with a
  dolly behind) ends at that hitch. So the boxes of a car and its caravan touch at the coupling and
  never overlap; a semitrailer overlaps its tractor only over the fifth wheel, as it does on the road;
- a coupled unit whose front hitch carries no load (a converter dolly, a full trailer) has a
  **drawbar**: a line from the hitch to its body;
- **hitches** as white dots, the **mass centre** as a small dot, each **wheel** as a 1 m stroke
  (a tyre's footprint seen from above), its **lateral force** as an arrow of
  :data:`FORCE_ARROW_M_PER_N` m per N along the unit's y axis.

The viewer's 2D y axis points down, so everything is drawn mirrored (y -> -y, heading ->
-heading): the vehicle's left is up on screen. Poses come from :func:`unit_poses`, drawn in a
frame that follows the towing unit's mass centre (:func:`view_poses`); a grey outline shows the
vehicle at its largest articulation angle whatever the time cursor.
"""

from __future__ import annotations

import numpy as np
from scipy.integrate import cumulative_trapezoid

UNIT_WIDTH_M = 2.5
"""Drawn width of every unit [m] (the vehicle file has tracks, not body widths)."""

WHEEL_CLEARANCE_M = 0.5
"""Body length ahead of the front axle and behind the rear axle [m]: a wheel's half diameter."""

TYRE_STROKE_M = 1.0
"""Drawn length of a wheel [m] (a tyre's diameter)."""

FORCE_ARROW_M_PER_N = 1.0 / 20000.0
"""Drawn length of a tyre-force arrow per newton of lateral force [m/N] (20 kN -> 1 m)."""


def unit_outline(unit) -> tuple[float, float]:
    """(x_min, x_max) [m] of a unit's drawn body in its own frame (module docstring)."""
    axles = [a.x_m for a in unit.axles]
    low = min(*axles, unit.cm_x_m) - WHEEL_CLEARANCE_M
    high = max(*axles, unit.cm_x_m) + WHEEL_CLEARANCE_M
    if unit.front_hitch_carries_load:
        high = 0.0  # a semitrailer or caravan starts at its kingpin or coupling
    elif has_drawbar(unit):
        high = min(high, 0.0)
    if unit.rear_hitch_x_m is not None and unit.rear_hitch_x_m < low:
        low = unit.rear_hitch_x_m  # ends at the hitch behind it, not past it
    return low, high


def is_coupled(unit) -> bool:
    """Whether the unit is pinned to a unit ahead of it (every unit but the towing one)."""
    return unit.front_hitch_carries_load is not None


def has_drawbar(unit) -> bool:
    """Whether the unit is towed on a drawbar: coupled, with a front hitch that carries no load."""
    return unit.front_hitch_carries_load is False


def hitch_points(unit) -> list[float]:
    """x [m] of the unit's hitches in its own frame: its front hitch (0) if coupled, its rear one."""
    points = [0.0] if is_coupled(unit) else []
    return points + ([unit.rear_hitch_x_m] if unit.rear_hitch_x_m is not None else [])


VIEW_MARGIN_M = 3.0
"""Room around the vehicle at rest in a top view's initial bounds [m] (its lateral motion)."""


def view_bounds(vehicle) -> tuple[float, float, float]:
    """(x_min, x_max, half width) [m] of a top view that holds the whole vehicle at rest, in the
    towing unit's frame, with VIEW_MARGIN_M around it."""
    origin, lows, highs = 0.0, [], []
    for unit in vehicle.units:
        low, high = unit_outline(unit)
        lows.append(origin + low)
        highs.append(origin + high)
        origin += unit.rear_hitch_x_m or 0.0
    return min(lows) - VIEW_MARGIN_M, max(highs) + VIEW_MARGIN_M, UNIT_WIDTH_M / 2 + VIEW_MARGIN_M


def unit_poses(vehicle, result) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Per unit (x [m], y [m], heading [rad]) of its frame origin in the road frame, each (n_t,).

    The road frame moves with the nominal motion: x is the distance ahead of V t. The heading
    comes from integrating r, the towing unit's position from its mass-centre velocity (V, v),
    every coupled unit's origin is the previous unit's rear hitch.
    """
    t = result.t
    r = result.state("r")
    heading = cumulative_trapezoid(r, t, initial=0.0)
    v = result.state("v")
    speed = result.speed_mps
    x_dot = speed * np.cos(heading) - v * np.sin(heading) - speed
    y_dot = speed * np.sin(heading) + v * np.cos(heading)
    x = cumulative_trapezoid(x_dot, t, initial=0.0)
    y = cumulative_trapezoid(y_dot, t, initial=0.0)
    poses = [(x, y, heading)]
    for i, previous in enumerate(vehicle.units[:-1], start=1):
        px, py, ph = poses[-1]
        hitch_x = px + previous.rear_hitch_x_m * np.cos(ph)
        hitch_y = py + previous.rear_hitch_x_m * np.sin(ph)
        poses.append((hitch_x, hitch_y, ph + result.state(f"phi_{i}")))
    return poses


def view_poses(vehicle, result) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """:func:`unit_poses` in the frame drawn: it follows the towing unit's mass centre without
    turning, so that the vehicle stays in view however far it drifts (a disturbed vehicle keeps a
    small heading offset and leaves its lane by hundreds of metres in a minute); headings are the
    road's."""
    poses = unit_poses(vehicle, result)
    x0, y0, _ = poses[0]
    return [(x - x0, y - y0, heading) for x, y, heading in poses]


def log_vehicle(rec, vehicle, result, entity: str, *, colour=None, labels: bool = True) -> None:
    """Log the vehicle's moving top view under ``entity/<unit>`` (module docstring).

    ``result`` is a :class:`~combistab.engines.RunResult` with at least one sample; its tyre
    forces (n_t, n_wheels) are drawn when it has them, wheels in axle order, left then right.
    ``colour``: RGB of the bodies (rerun's per-entity colours when None); ``labels``: name the units.
    """
    import rerun as rr

    times = [rr.TimeColumn("sim_time", duration=result.t)]
    has_forces = result.tyre_force.ndim == 2 and len(result.tyre_force) == len(result.t)
    first_wheel = 0
    for unit, (x, y, heading) in zip(vehicle.units, view_poses(vehicle, result), strict=True):
        path = f"{entity}/{unit.name}"
        low, high = unit_outline(unit)
        rec.log(
            f"{path}/body",
            rr.Boxes2D(
                mins=[[low, -UNIT_WIDTH_M / 2]],
                sizes=[[high - low, UNIT_WIDTH_M]],
                labels=[unit.name] if labels else None,
                colors=[colour] if colour is not None else None,
            ),
            static=True,
        )
        if has_drawbar(unit):
            rec.log(
                f"{path}/drawbar",
                rr.LineStrips2D([[[0.0, 0.0], [high, 0.0]]], radii=0.08, colors=[colour or (200, 200, 200)]),
                static=True,
            )
        rec.log(
            f"{path}/hitches",
            rr.Points2D([[h, 0.0] for h in hitch_points(unit)], radii=0.22, colors=[(255, 255, 255)]),
            static=True,
        )
        rec.log(
            f"{path}/mass_centre",
            rr.Points2D([[unit.cm_x_m, 0.0]], radii=0.15, colors=[(255, 210, 0)]),
            static=True,
        )
        # Mirrored for the viewer's downward y axis (module docstring): left wheel (+y) drawn at -y.
        wheels = np.array([[a.x_m, -side * a.track_m / 2] for a in unit.axles for side in (1, -1)])
        strokes = [[[wx - TYRE_STROKE_M / 2, wy], [wx + TYRE_STROKE_M / 2, wy]] for wx, wy in wheels]
        rec.log(f"{path}/wheels", rr.LineStrips2D(strokes, radii=0.14, colors=[(170, 170, 170)]), static=True)
        zeros = np.zeros_like(heading)
        quaternion = np.column_stack([zeros, zeros, np.sin(-heading / 2), np.cos(-heading / 2)])
        rec.send_columns(
            path,
            indexes=times,
            columns=rr.Transform3D.columns(
                translation=np.column_stack([x, -y, zeros]), quaternion=quaternion
            ),
        )
        n = len(wheels)
        if has_forces and result.tyre_force.shape[1] >= first_wheel + n:
            forces = result.tyre_force[:, first_wheel : first_wheel + n]
            vectors = np.stack([np.zeros_like(forces), -forces * FORCE_ARROW_M_PER_N], axis=-1).reshape(-1, 2)
            # Origins and colour once (static), only the vectors per sample: a third of the size.
            rec.log(
                f"{path}/tyre_forces",
                rr.Arrows2D.from_fields(origins=wheels, colors=[(255, 140, 40)] * n, radii=0.08),
                static=True,
            )
            rec.send_columns(
                f"{path}/tyre_forces",
                indexes=times,
                columns=rr.Arrows2D.columns(vectors=vectors).partition([n] * len(result.t)),
            )
        first_wheel += n
    _log_largest_articulation(rec, vehicle, result, entity, label=labels)


def _log_largest_articulation(rec, vehicle, result, entity: str, *, label: bool) -> None:
    """A static outline of the vehicle at the sample of its largest articulation angle, so that
    the view shows the run's worst moment whatever the time cursor (a single unit has none);
    ``label``: say when and how large (one engine of a case, where several overlap)."""
    import rerun as rr

    angles = [s for s in result.states if s.startswith("phi_")]
    if not angles:
        return
    largest = np.max(np.abs(np.column_stack([result.state(s) for s in angles])), axis=1)
    k = int(np.argmax(largest))
    strips = []
    for unit, (x, y, heading) in zip(vehicle.units, view_poses(vehicle, result), strict=True):
        low, high = unit_outline(unit)
        w = UNIT_WIDTH_M / 2
        corners = np.array([[low, -w], [high, -w], [high, w], [low, w], [low, -w]])
        c, s = np.cos(heading[k]), np.sin(heading[k])
        px = x[k] + c * corners[:, 0] - s * corners[:, 1]
        py = y[k] + s * corners[:, 0] + c * corners[:, 1]
        strips.append(np.column_stack([px, -py]))  # mirrored (module docstring)
    rec.log(
        f"{entity}/largest_articulation",
        rr.LineStrips2D(
            strips,
            radii=0.04,
            colors=[(110, 110, 110)],
            labels=(
                [f"largest articulation, {largest[k]:.3g} rad at t = {result.t[k]:.1f} s"]
                + [""] * (len(strips) - 1)
                if label
                else None
            ),
        ),
        static=True,
    )
