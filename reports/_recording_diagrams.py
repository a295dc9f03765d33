"""The recording's two diagrams over speed, drawn as 2D scenes with their own axes, ticks and
legend (a 2D view keeps equal axis scales and its y axis points down, so y is drawn negated):

- ``/bifurcation``: the amplitude of phi_1 over V, x = V [m/s], y = :data:`AMPLITUDE_SCALE` x
  amplitude [rad]. Per loading (one colour each, its value written on its branch): AUTO-07p's
  limit-cycle branch, thick where the cycle is stable, thin and lighter where it is unstable; the
  normal form's branch (order 5 a hairline in the loading's colour, order 3 grey), the engines'
  Fig. 5 thresholds and onset speeds (on the V axis) as dots in the engine's colour. A legend in
  the top right says which is which.
- ``/eigenvalues``: per loading the loci of the eigenvalues of A(V) (upper half plane, x = Re
  [1/s], y = Im [rad/s]) with the pair on the imaginary axis at V_c marked and labelled (for a
  sweep, whose pairs meet near one point, in a column above the plot: loading and V_c).

Entity paths name loadings in words (``/bifurcation/d1=0.50 m/AUTO-07p stable``).
"""

from __future__ import annotations

import numpy as np

from ._recording_cases import entity_path
from ._recording_colours import engine_rgb, lighter, loading_rgb

AMPLITUDE_SCALE = 10.0
"""Drawn units per radian of amplitude in the bifurcation diagram (x: 1 per m/s)."""

TOP_RAD = 1.0
"""The bifurcation diagram's amplitude axis ends here [rad]."""

LEGEND_COLUMNS = 2
"""Columns of the bifurcation diagram's legend, above the plot."""

GREY = (150, 150, 150)


def _completed(results, study: str):
    return [r for r in results.of(study) if r.status == "completed"]


def diagram_loadings(results) -> list[str]:
    """The loadings (path parts, in batch order) the diagrams show: those of the completed
    predict and cycles runs."""
    from combistab.scenarios import loading_path_segment

    runs = _completed(results, "predict") + _completed(results, "cycles")
    return list(dict.fromkeys(loading_path_segment(r, results.sweep) for r in runs))


def _colours(results) -> dict[str, tuple[int, int, int]]:
    loadings = diagram_loadings(results)
    return {name: loading_rgb(k, len(loadings)) for k, name in enumerate(loadings)}


def bifurcation_speeds(results) -> tuple[float, float]:
    """The bifurcation diagram's speed span [m/s]: the lowest V_c - 10 to the highest V_c + 8
    (10 to 40 without a V_c)."""
    speeds = []
    for run in _completed(results, "predict"):
        for prediction in (run.document.get("predictions") or {}).values():
            if prediction.get("critical_speed_mps") is not None:
                speeds.append(prediction["critical_speed_mps"])
    return (min(speeds) - 10.0, max(speeds) + 8.0) if speeds else (10.0, 40.0)


def _y(amplitude):
    return -AMPLITUDE_SCALE * np.asarray(amplitude, dtype=float)


def _stability_strips(speed, amplitude, stable) -> tuple[list, list]:
    """(stable strips, unstable strips) of a branch up to TOP_RAD: its points split where stability
    changes (each strip shares its end point with the next, so that the branch is drawn unbroken)."""
    points = np.column_stack([speed, _y(amplitude)])
    inside = np.asarray(amplitude) <= TOP_RAD  # above the axis' top: the legend's place
    strips: tuple[list, list] = ([], [])
    start = 0
    for k in range(1, len(points) + 1):
        if k == len(points) or stable[k] != stable[start] or inside[k] != inside[start]:
            strip = points[start : min(k + 1, len(points))]
            if len(strip) > 1 and inside[start]:
                strips[0 if stable[start] else 1].append(strip)
            start = k
    return strips


def log_bifurcation(rec, results) -> None:
    """The bifurcation diagram (module docstring)."""
    import rerun as rr
    from combistab.scenarios import loading_path_segment

    colours = _colours(results)
    sweep = len(colours) > 1
    has5 = any("order5_branch_speed_mps" in r.arrays() for r in _completed(results, "predict"))
    for run in _completed(results, "predict"):
        loading = loading_path_segment(run, results.sweep)
        arrays = run.arrays()
        for order in (3, 5):
            if f"order{order}_branch_speed_mps" not in arrays:
                continue
            speeds = arrays[f"order{order}_branch_speed_mps"]
            branch = arrays[f"order{order}_branch_amplitude_rad"][:, :, 0]  # [unstable, stable]
            strips = [
                np.column_stack([speeds[ok], _y(branch[ok, b])])
                for b in range(branch.shape[1])
                if (ok := np.isfinite(branch[:, b]) & (branch[:, b] <= TOP_RAD)).sum() > 1
            ]
            if sweep:  # the loading's colour for its highest order; order 3 grey beside order 5
                colour = colours[loading] if order == 5 or not has5 else GREY
            else:
                colour = GREY if order == 3 else (235, 235, 235)
            if strips:
                rec.log(
                    entity_path("bifurcation", loading, "normal form", f"order {order}"),
                    rr.LineStrips2D(strips, colors=[colour], radii=0.03 if sweep else 0.06),
                    static=True,
                )
    for run in _completed(results, "cycles"):
        branch = run.document.get("branch") or {}  # None: no Hopf point in the range
        if not branch.get("speed_mps"):
            continue
        loading = loading_path_segment(run, results.sweep)
        colour = colours[loading]
        amplitude = np.asarray(next(iter(branch["amplitude_rad"].values())), dtype=float)
        speed = np.asarray(branch["speed_mps"], dtype=float)
        stable, unstable = _stability_strips(speed, amplitude, list(branch["stable"]))
        for name, strips, width, rgb in (
            ("AUTO-07p stable", stable, 0.14, colour),
            ("AUTO-07p unstable", unstable, 0.06, lighter(colour)),
        ):
            if strips:
                rec.log(
                    entity_path("bifurcation", loading, name),
                    rr.LineStrips2D(strips, colors=[rgb], radii=width),
                    static=True,
                )
        if sweep:
            _name_branch(rec, results, run, loading, speed, amplitude, colour, list(colours).index(loading))
    for run in _completed(results, "fig5"):
        loading = loading_path_segment(run, results.sweep)
        for engine in run.document.get("engines") or []:
            if engine.get("threshold_rad") is not None and run.document.get("speed_mps") is not None:
                rec.log(
                    entity_path("bifurcation", loading, "Fig. 5 threshold", engine["engine"]),
                    rr.Points2D(
                        [[run.document["speed_mps"], _y(engine["threshold_rad"])]],
                        colors=[engine_rgb(engine["engine"])],
                        radii=0.3,
                    ),
                    static=True,
                )
    for run in _completed(results, "onset"):
        if run.document.get("onset_speed_mps") is not None:
            loading = loading_path_segment(run, results.sweep)
            name = run.parameters.get("engine", "")
            rec.log(
                entity_path("bifurcation", loading, "onset", name),
                rr.Points2D([[run.document["onset_speed_mps"], 0.0]], colors=[engine_rgb(name)], radii=0.22),
                static=True,
            )
    _log_bifurcation_axes(rec, results, sweep, colours, has5)


LABEL_LEVELS_RAD = (0.1, 0.25, 0.4, 0.55)
"""Amplitudes at which a sweep's branches are named, loading k at level k mod 4, so that the
names of neighbouring branches do not sit side by side."""


def _name_branch(rec, results, run, loading, speed, amplitude, colour, k: int) -> None:
    """Name a sweep's branch ("0.50 m") where it first reaches its label level."""
    import rerun as rr
    from combistab.scenarios import loading_path_segment

    reached = np.flatnonzero(amplitude >= LABEL_LEVELS_RAD[k % len(LABEL_LEVELS_RAD)])
    at = reached[0] if len(reached) else len(amplitude) - 1
    words = loading_path_segment(run, results.sweep).split("=", 1)[-1]
    rec.log(
        entity_path("bifurcation", loading, "name"),
        rr.Points2D([[speed[at], _y(amplitude[at])]], radii=0.12, colors=[colour], labels=[words]),
        static=True,
    )


def _log_bifurcation_axes(rec, results, sweep: bool, colours, has5: bool) -> None:
    import rerun as rr

    low, high = bifurcation_speeds(results)
    rec.log(
        "/bifurcation/axes",
        rr.LineStrips2D([[[low, 0.0], [high, 0.0]], [[low, 0.0], [low, _y(TOP_RAD)]]], colors=[(90, 90, 90)]),
        static=True,
    )
    step = 2.0 if high - low <= 24 else 5.0
    speed_ticks = np.arange(np.ceil(low / step) * step, high + 1e-9, step)
    rec.log(
        "/bifurcation/ticks/speed",
        rr.Points2D(
            np.column_stack([speed_ticks, np.full_like(speed_ticks, 0.35)]),
            radii=0.04,
            labels=[f"{v:g} m/s" for v in speed_ticks],
            colors=[(120, 120, 120)],
        ),
        static=True,
    )
    amplitude_ticks = np.arange(0.2, TOP_RAD + 1e-9, 0.2)
    rec.log(
        "/bifurcation/ticks/amplitude",
        rr.Points2D(
            np.column_stack([np.full_like(amplitude_ticks, low), _y(amplitude_ticks)]),
            radii=0.04,
            labels=[f"{a:.1f} rad" for a in amplitude_ticks],
            colors=[(120, 120, 120)],
        ),
        static=True,
    )
    colour = next(iter(colours.values()), loading_rgb(0, 1))
    rows = []  # only what the diagram holds
    if any((r.document.get("branch") or {}).get("speed_mps") for r in _completed(results, "cycles")):
        rows += [
            ("line", colour, 0.14, "AUTO-07p: stable cycle"),
            ("line", lighter(colour), 0.06, "AUTO-07p: unstable cycle"),
        ]
    if _completed(results, "predict"):
        rows.append(
            (
                "line",
                colour if sweep else (235, 235, 235),
                0.03 if sweep else 0.06,
                f"normal form, order {5 if has5 else 3}",
            )
        )
    if not sweep and has5:
        rows.append(("line", GREY, 0.06, "normal form, order 3"))
    if _completed(results, "onset") or _completed(results, "fig5"):
        rows.append(("dot", engine_rgb("native"), 0.22, "engine onset (V axis), threshold"))
    if sweep and colours:
        names = list(_loading_names(results, colours))
        rows.append(("line", loading_rgb(0, 2), 0.14, f"{names[0]} (purple) to {names[-1]} (yellow)"))
    for k, (kind, rgb, radius, text) in enumerate(rows):
        # Above the plot (its top is TOP_RAD), LEGEND_COLUMNS across; each label under its glyph.
        column, row = k % LEGEND_COLUMNS, k // LEGEND_COLUMNS
        x = low + (high - low) * (column + 0.5) / LEGEND_COLUMNS
        y = _y(TOP_RAD) - 1.2 - 1.4 * (legend_rows(results) - 1 - row)
        glyph = f"/bifurcation/legend/{k}"
        if kind == "line":
            rec.log(
                glyph,
                rr.LineStrips2D([[[x - 1.0, y], [x + 1.0, y]]], colors=[rgb], radii=radius),
                static=True,
            )
        else:
            rec.log(glyph, rr.Points2D([[x, y]], colors=[rgb], radii=radius), static=True)
        rec.log(
            f"{glyph}/text",
            rr.Points2D([[x, y + 0.1]], radii=0.0, labels=[text], colors=[(210, 210, 210)]),
            static=True,
        )


def _loading_names(results, colours) -> dict[str, tuple[int, int, int]]:
    """Loading in words ("d1 = 0.50 m") -> its colour, for the diagrams' legends."""
    from combistab.scenarios import loading_path_segment, loading_text

    names = {}
    for run in _completed(results, "predict") + _completed(results, "cycles"):
        names.setdefault(loading_text(run, results.sweep), colours[loading_path_segment(run, results.sweep)])
    return names


def legend_rows(results=None) -> int:
    """Rows of the bifurcation diagram's legend (5 entries)."""
    return -(-5 // LEGEND_COLUMNS)


def bifurcation_bounds(results):
    """The bifurcation view's initial bounds: the speed span, amplitudes 0 to TOP_RAD."""
    import rerun.blueprint as rrb

    low, high = bifurcation_speeds(results)
    top = _y(TOP_RAD) - 1.2 - 1.4 * legend_rows(results)
    return rrb.VisualBounds2D(x_range=[low - 1.5, high + 0.5], y_range=[top, 1.0])


RE_RANGE = (-12.0, 2.0)
"""The eigenvalue view's real-part span [1/s] (farther left: fast, well-damped modes)."""


def log_eigenvalues(rec, results) -> None:
    """The eigenvalue loci per loading, V_c marked (module docstring)."""
    import rerun as rr
    from combistab.scenarios import loading_path_segment, loading_text

    colours = _colours(results)
    sweep = len(colours) > 1
    top = 1.0
    named = []
    for run in _completed(results, "predict"):
        arrays = run.arrays()
        if "eigenvalues" not in arrays:
            continue
        loading = loading_path_segment(run, results.sweep)
        values = arrays["eigenvalues"].ravel()
        keep = (values.imag >= 0) & (values.real > RE_RANGE[0]) & (values.real < RE_RANGE[1])
        top = max(top, float(np.max(values.imag[keep], initial=0.0)))
        rec.log(
            entity_path("eigenvalues", loading, "loci"),
            rr.Points2D(
                np.column_stack([values.real[keep], -values.imag[keep]]),
                radii=0.04,
                colors=[colours[loading]],
            ),
            static=True,
        )
        prediction = next(iter((run.document.get("predictions") or {}).values()), {})
        critical = prediction.get("critical_speed_mps")
        if critical is not None:
            omega = prediction.get("frequency_rad_s") or 0.0
            rec.log(
                entity_path("eigenvalues", loading, "V_c"),
                rr.Points2D(
                    [[0.0, -omega]],
                    radii=0.12,
                    colors=[colours[loading]],
                    labels=None if sweep else [f"V_c = {critical:.2f} m/s"],
                ),
                static=True,
            )
            if sweep:  # the pairs of every loading meet near one point: name them in a column
                named.append(
                    (f"{loading_text(run, results.sweep)}: V_c = {critical:.2f} m/s", colours[loading])
                )
    for k, (words, colour) in enumerate(named):
        rec.log(
            f"/eigenvalues/legend/{k}",
            rr.Points2D(
                [[RE_RANGE[0] + 0.5, -(top + 1.0 + 0.5 * k)]], radii=0.1, colors=[colour], labels=[words]
            ),
            static=True,
        )
    low, high = RE_RANGE
    rec.log(
        "/eigenvalues/axes",
        rr.LineStrips2D([[[low, 0.0], [high, 0.0]], [[0.0, 0.0], [0.0, -top - 0.5]]], colors=[(90, 90, 90)]),
        static=True,
    )
    ticks = np.arange(low, high + 1e-9, 2.0)
    rec.log(
        "/eigenvalues/ticks/re",
        rr.Points2D(
            np.column_stack([ticks, np.full_like(ticks, 0.3)]),
            radii=0.03,
            labels=[f"{x:g}" for x in ticks[:-1]] + ["Re [1/s]"],
            colors=[(120, 120, 120)],
        ),
        static=True,
    )
    ticks = np.arange(1.0, top + 0.5, 1.0)
    rec.log(
        "/eigenvalues/ticks/im",
        rr.Points2D(
            np.column_stack([np.full_like(ticks, low), -ticks]),
            radii=0.03,
            labels=[f"{y:g} rad/s" for y in ticks],
            colors=[(120, 120, 120)],
        ),
        static=True,
    )
