"""The layout the viewer opens a batch recording with (a rerun blueprint).

The first tab, **overview**, answers "do the engines agree, and does the theory match" without a
click: left, the bifurcation diagram (AUTO-07p vs the normal form vs the engines) above the
verdicts table; right, per case (one loading: each speed) or per speed (a sweep: every loading
in one view, one colour per loading: the reference engine's angles) the articulation angles of
every engine overlaid with the linear envelope, beside each engine's difference from the
reference engine. At most
:data:`OVERVIEW_ROWS` rows; the view names say so when there are more.

Then one tab per loading (``cases`` without a sweep) with, per case, the overlay, the difference
and the top view of every engine's vehicle; then the bifurcation diagram with every normal form,
the eigenvalues, the Fig. 5 cases, the runs table and the inputs. Every plot's amplitude axis is
fitted to its simulated signals, so the envelope never rescales it, and its legend sits in the
corner its signals leave free.
"""

from __future__ import annotations

import numpy as np

from ._recording_cases import (
    ENVELOPE_MARGIN,
    differences_text,
    entity_path,
    largest_differences,
    legend_corner,
    loading_vehicle,
    simulation_cases,
)
from ._recording_cases import angles as _angles
from ._recording_lateral import lateral_tab

OVERVIEW_ROWS = 4
"""Cases (or speeds of a sweep) shown in the overview; all are in the loading tabs."""

MAX_LEGEND_ENTRIES = 6
"""A sweep view with more series than this hides its legend (its name says which colour is which)."""

CASES_PER_TAB = 4
"""Cases side by side in one loading tab (more go to further tabs)."""


def case_peak(case) -> float:
    """The largest simulated |phi_i| of a case over its engines [rad] (0 if it has none)."""
    return max((float(np.max(np.abs(_angles(r)[1]), initial=0.0)) for r in case.runs.values()), default=0.0)


def _y_axis(peak: float):
    import rerun.blueprint as rrb

    return rrb.ScalarAxis(range=(-ENVELOPE_MARGIN * peak, ENVELOPE_MARGIN * peak)) if peak > 0 else None


def _corner(cases):
    t, x = _angles(next(iter(cases[0].runs.values())))
    return legend_corner(t, x)


def time_axis(end_s: float):
    """A time axis showing 0 to ``end_s`` [s] whatever the time cursor."""
    import rerun.blueprint as rrb

    return rrb.TimeAxis(
        view_range=rrb.TimeRange(
            start=rrb.TimeRangeBoundary.absolute(seconds=0.0),
            end=rrb.TimeRangeBoundary.absolute(seconds=end_s),
        )
    )


def _end(cases) -> float:
    """The longest run of ``cases`` [s]."""
    return max(float(_angles(r)[0][-1]) for c in cases for r in c.runs.values())


def _shades(case) -> str:
    """ " (phi_1 darkest to phi_3 lightest)" for a case with several articulation angles, else ""."""
    n = _angles(next(iter(case.runs.values())))[1].shape[1]
    return f" (phi_1 darkest to phi_{n} lightest)" if n > 1 else ""


def _legend(cases, visible: bool):
    import rerun.blueprint as rrb

    return rrb.PlotLegend(corner=_corner(cases), visible=visible)


def _overlay(case, *, legend: bool = True):
    import rerun.blueprint as rrb

    return rrb.TimeSeriesView(
        origin=case.path("articulation"),
        name=f"{case.title}: articulation, every engine [rad]{_shades(case)}"
        + ("" if legend else " (colours as in the first)"),
        axis_x=time_axis(_end([case])),
        axis_y=_y_axis(case_peak(case)),
        plot_legend=_legend([case], legend),
    )


def _difference(case, *, legend: bool = True):
    import rerun.blueprint as rrb

    if len(case.runs) < 2:
        return rrb.TextDocumentView(
            origin="/notes/single_engine", name=f"{case.title}: one engine, no difference to show"
        )
    return rrb.TimeSeriesView(
        origin=case.path("difference"),
        axis_x=time_axis(_end([case])),
        axis_y=_difference_axis(largest_differences(case).values()),
        name=f"{case.title}: |engine - {case.reference}| <= "
        f"{differences_text(largest_differences(case))} rad",
        plot_legend=_legend([case], legend),
    )


def _vehicle(results, case, vehicles: dict):
    import rerun.blueprint as rrb

    from ._vehicle_drawing import view_bounds

    low, high, half_width = view_bounds(loading_vehicle(results, case.runs[case.reference], vehicles))
    return rrb.Spatial2DView(
        origin=case.path("vehicle"),
        name=f"{case.title}: top view to scale, " + ", ".join(case.runs) + " (tyre forces 20 kN per m)",
        visual_bounds=rrb.VisualBounds2D(x_range=[low, high], y_range=[-half_width, half_width]),
    )


def sweep_path(case, *more: str) -> str:
    """``/by loading/<speed>[/<disturbance>]/<loading>/more...``: a sweep's reference-engine angles
    again, coloured and named by loading, for the overview (escaped)."""
    return _by_speed(case) + "/" + entity_path(case.loading, *more)[1:]


def _by_speed(case) -> str:
    """``/by loading/<speed>[/<disturbance>]``: the origin of a sweep's overview view of a speed."""
    return entity_path("by loading", case.speed, *((case.disturbance,) if case.disturbance else ()))


def _sweep_overlay(results, group):
    """The reference engine's articulation for every loading of one speed, one colour each."""
    import rerun.blueprint as rrb

    engines = ", ".join(dict.fromkeys(c.reference for c in group))
    n = sum(_angles(c.runs[c.reference])[1].shape[1] for c in group)
    return rrb.TimeSeriesView(
        origin=_by_speed(group[0]),
        name=f"{_speed_words(group)}: {engines}, every loading [rad] ({_colour_words(results, group)})",
        axis_x=time_axis(_end(group)),
        axis_y=_y_axis(max(case_peak(c) for c in group)),
        plot_legend=rrb.PlotLegend(corner=_corner(group), visible=n <= MAX_LEGEND_ENTRIES),
    )


def _difference_axis(largest):
    """A difference view's amplitude axis: +-1.15 x the largest difference it shows (the viewer's
    own fit leaves differences of 1e-11 rad on a +-1 axis)."""
    import rerun.blueprint as rrb

    top = max(largest, default=0.0)
    return rrb.ScalarAxis(range=(-ENVELOPE_MARGIN * top, ENVELOPE_MARGIN * top)) if top > 0 else None


def _largest(group) -> str:
    """The largest difference of each engine over the cases of a group, as text."""
    largest: dict[str, float] = {}
    for case in group:
        for engine, value in largest_differences(case).items():
            largest[engine] = max(largest.get(engine, 0.0), value)
    return differences_text(largest)


def _speed_words(group) -> str:
    return group[0].speed.replace("=", " = ")


def _colour_words(results, group) -> str:
    """How a sweep view's colours map to loadings: "d1 = 0.05 m purple to d1 = 1.30 m yellow"."""
    from combistab.scenarios import loading_text

    first, last = (next(iter(c.runs.values())) for c in (group[0], group[-1]))
    return f"{loading_text(first, results.sweep)} purple to {loading_text(last, results.sweep)} yellow"


def _sweep_difference(results, group):
    """Every other engine minus the reference, every loading of one speed, in the engines' colours
    (the question is whether the engines agree, whichever the loading)."""
    import rerun.blueprint as rrb

    if all(len(c.runs) < 2 for c in group):
        return rrb.TextDocumentView(origin="/notes/single_engine", name="one engine per case: no difference")
    n = sum(_angles(r)[1].shape[1] for c in group for e, r in c.runs.items() if e != c.reference)
    return rrb.TimeSeriesView(
        origin="/difference",
        contents=[c.path("difference") + "/**" for c in group if len(c.runs) > 1],
        axis_x=time_axis(_end(group)),
        axis_y=_difference_axis(v for c in group for v in largest_differences(c).values()),
        name=f"{_speed_words(group)}: |engine - {group[0].reference}| <= {_largest(group)} rad, "
        "every loading",
        plot_legend=rrb.PlotLegend(corner=_corner(group), visible=n <= MAX_LEGEND_ENTRIES),
    )


def _has_order5(results) -> bool:
    """Whether a completed prediction has an order-5 branch (the overview then hides order 3)."""
    return any(
        "order5_branch_speed_mps" in r.arrays() for r in results.of("predict") if r.status == "completed"
    )


def _bifurcation_view(results, *, sweep: bool):
    import rerun.blueprint as rrb

    from ._recording_diagrams import bifurcation_bounds, diagram_loadings

    contents = ["+ /bifurcation/**"]
    if sweep and _has_order5(results):  # the overview keeps order 5 only: 3 x 8 branches would hide AUTO's
        contents += [
            "- " + entity_path("bifurcation", loading, "normal form", "order 3")
            for loading in diagram_loadings(results)
        ]
    return rrb.Spatial2DView(
        origin="/bifurcation",
        contents=contents,
        name="does the theory match? amplitude of phi_1 [rad] over V [m/s]",
        visual_bounds=bifurcation_bounds(results),
    )


def batch_blueprint(results, *, active_tab: int | str | None = None):
    """(blueprint, origins of its views): the layout the viewer opens the batch recording with,
    on its first tab (or ``active_tab``, a tab's index or name)."""
    import rerun.blueprint as rrb
    from combistab.scenarios import loading_text

    from ._plots import sampled
    from ._recording_diagrams import bifurcation_bounds

    cases = simulation_cases(results, [r for r in results.of("simulate") if sampled(r)])
    loadings = list(dict.fromkeys(c.loading for c in cases))
    sweep = len(loadings) > 1
    if sweep:
        groups = {}
        for case in cases:
            groups.setdefault((case.speed, case.disturbance), []).append(case)
        rows = [
            rrb.Horizontal(_sweep_overlay(results, g), _sweep_difference(results, g))
            for g in list(groups.values())[:OVERVIEW_ROWS]
        ]
        shown, total = min(len(groups), OVERVIEW_ROWS), len(groups)
    else:
        # One legend per column (the first row's): every case has the same engines and colours.
        rows = [
            rrb.Horizontal(_overlay(c, legend=k == 0), _difference(c))
            for k, c in enumerate(cases[:OVERVIEW_ROWS])
        ]
        shown, total = min(len(cases), OVERVIEW_ROWS), len(cases)
    fig5_engines = dict.fromkeys(
        r.parameters["engine"] for r in results.of("fig5") if r.status == "completed"
    )
    fig5_end = _fig5_end(results)
    if not rows:  # no simulate runs: the Fig. 5 cases of every engine, else the eigenvalues
        rows = [_fig5_view(e, fig5_end) for e in fig5_engines] or [
            rrb.Spatial2DView(origin="/eigenvalues", name="eigenvalues: Re [1/s] vs Im [rad/s], V_c marked")
        ]
    verdicts = rrb.TextDocumentView(origin="/verdicts", name="verdicts: every cross-check, failed first")
    right_name = "do the engines agree?" + (
        f" (first {shown} of {total}; all in the tabs)" if shown < total else ""
    )
    main = rrb.Horizontal(
        rrb.Vertical(_bifurcation_view(results, sweep=sweep), verdicts, row_shares=[3, 2]),
        rrb.Vertical(*rows, name=right_name),
        column_shares=[1, 1] if sweep else [2, 3],
        name="overview",
    )
    tabs = [main]
    lateral = lateral_tab(results)
    if lateral is not None:
        # a batch of lateral runs alone opens on them (its overview has nothing else to show)
        alone = not (cases or fig5_engines or results.of("predict") or results.of("cycles"))
        tabs.insert(0 if alone else 1, lateral)
    vehicles: dict = {}
    for loading in loadings:
        of_loading = [c for c in cases if c.loading == loading]
        run = next(iter(of_loading[0].runs.values()))
        title = loading_text(run, results.sweep) if run.loading is not None else "cases"
        for start in range(0, len(of_loading), CASES_PER_TAB):
            part = of_loading[start : start + CASES_PER_TAB]
            suffix = f" ({start // CASES_PER_TAB + 1})" if len(of_loading) > CASES_PER_TAB else ""
            tabs.append(
                rrb.Horizontal(
                    *[
                        rrb.Vertical(
                            _overlay(c, legend=k == 0),
                            _difference(c),
                            _vehicle(results, c, vehicles),
                            row_shares=[2, 2, 3],
                        )
                        for k, c in enumerate(part)
                    ],
                    name=title + suffix,
                )
            )
    if any(r.status == "completed" for r in results.of("predict") + results.of("cycles")):
        tabs.append(
            rrb.Horizontal(
                rrb.Spatial2DView(
                    origin="/bifurcation",
                    name="bifurcation: phi_1 amplitude [rad] over V [m/s], every normal form",
                    visual_bounds=bifurcation_bounds(results),
                ),
                name="bifurcation",
            )
        )
    if any(r.status == "completed" for r in results.of("predict")):
        tabs.append(
            rrb.Horizontal(
                rrb.Spatial2DView(
                    origin="/eigenvalues", name="eigenvalues: Re [1/s] vs Im [rad/s], V_c marked"
                ),
                name="eigenvalues",
            )
        )
    if fig5_engines:
        tabs.append(rrb.Vertical(*[_fig5_view(e, fig5_end) for e in fig5_engines], name="Fig. 5"))
    tabs.append(
        rrb.Horizontal(
            rrb.TextDocumentView(origin="/batch/runs", name="runs: status and model's range"),
            rrb.TextLogView(origin="/batch/outside_range", name="outside the model's range"),
            name="runs",
        )
    )
    tabs.append(
        rrb.Horizontal(
            rrb.TextDocumentView(origin="/inputs/scenario", name="scenario"),
            rrb.TextDocumentView(origin="/inputs/vehicle", name="vehicle"),
            name="inputs",
        )
    )
    blueprint = rrb.Blueprint(rrb.Tabs(*tabs, active_tab=active_tab), collapse_panels=True)
    origins = [view.origin for view in views(blueprint.root_container)]
    return blueprint, origins


def _fig5_view(engine: str, end_s: float):
    import rerun.blueprint as rrb

    return rrb.TimeSeriesView(
        origin=entity_path("fig5", engine),
        axis_x=time_axis(end_s),
        plot_legend=rrb.PlotLegend(corner=rrb.Corner2D.RightTop),  # case c grows, then stops early
        name=f"Fig. 5 cases, {engine}: phi_1 [rad], a decays, b (below the threshold) decays, c grows",
    )


def _fig5_end(results) -> float:
    """The longest Fig. 5 case of the batch [s] (1 without one)."""
    from ._plots import _fig5_cases

    ends = [1.0]
    for run in results.of("fig5"):
        if run.status == "completed":
            arrays = run.arrays()
            ends += [float(arrays[f"case_{c['label']}_t"][-1]) for c in _fig5_cases(run)]
    return max(ends)


def views(container):
    """Every view in a blueprint container tree."""
    for item in container.contents:
        if hasattr(item, "contents") and not hasattr(item, "origin"):
            yield from views(item)
        else:
            yield item
