"""A lateral study in the batch recording: its table and, per speed, the signals the measures read.

Entities (``/lateral/...``): ``table`` (the report's lateral section as markdown) and per run
``<speed>/pulse/<source>`` (the rearmost unit's yaw rate after the pulse steer [rad/s], whose peak
ratio is the PBS yaw damping) and ``<speed>/lane change/<source>/{steered axle, last axle}`` (the
lateral positions [m] whose difference is the offtracking), sources the linear model and each
engine, coloured as everywhere. :func:`lateral_tab` is the tab that shows them.
"""

from __future__ import annotations

from combistab.scenarios import loading_path_segment, loading_text

from ._lateral_report import lateral_markdown, lateral_runs, nearest_rule_speed, speed_words
from ._recording_cases import entity_path
from ._recording_colours import engine_rgb

LINEAR_RGB = (40, 40, 40)
"""The linear model's colour (black in the PNG plots)."""

MAX_SPEEDS_SHOWN = 4
"""Speeds given a column in the lateral tab (those nearest 100 km/h); the table has every speed."""


def _runs(results):
    return sorted(lateral_runs(results), key=lambda r: r.document["speed_mps"])


def _case(results, run) -> tuple[str, str]:
    """(path segment, title) of a lateral run: its speed, after its loading in a sweep."""
    if run.loading is None:
        return speed_words(run), speed_words(run)
    return (
        f"{loading_path_segment(run, results.sweep)}, {speed_words(run)}",
        f"{loading_text(run, results.sweep)}, {speed_words(run)}",
    )


def _shown(results):
    return nearest_rule_speed(lateral_runs(results), MAX_SPEEDS_SHOWN)


def _colour(source: str):
    return LINEAR_RGB if source == "linear" else engine_rgb(source)


def log_lateral(rec, results) -> None:
    """Log the lateral table and every lateral run's pulse and lane-change signals."""
    import rerun as rr

    lines = lateral_markdown(results)
    if not lines:
        return
    rec.log("/lateral/table", rr.TextDocument("\n".join(lines), media_type="text/markdown"), static=True)
    for run in _runs(results):
        arrays = run.arrays()
        case = _case(results, run)[0]
        for source in ["linear", *[n for n in run.document["yaw_damping"] if n != "linear"]]:
            rates = arrays.get(f"{source}_pulse_yaw_rates")
            if rates is not None:
                path = entity_path("lateral", case, "pulse", source)
                times = [rr.TimeColumn("sim_time", duration=arrays["pulse_t_s"])]
                rec.send_columns(path, indexes=times, columns=rr.Scalars.columns(scalars=rates[:, -1]))
                damping = (run.document["yaw_damping"].get(source) or {}).get("damping_ratio")
                name = source + ("" if damping is None else f", peak-ratio damping {damping:.3f}")
                rec.log(path, rr.SeriesLines(names=[name], colors=[_colour(source)]), static=True)
            for axle, width in (("steered axle", 1.0), ("last axle", 2.0)):
                key = f"{source}_lane_{'steered' if axle == 'steered axle' else 'last'}_y_m"
                if key not in arrays:
                    continue
                path = entity_path("lateral", case, "lane change", source, axle)
                times = [rr.TimeColumn("sim_time", duration=arrays["lane_t_s"])]
                rec.send_columns(path, indexes=times, columns=rr.Scalars.columns(scalars=arrays[key]))
                off = run.document["offtracking_m"].get(source)
                label = f"{source} {axle}" + (
                    f", offtracking {off:.2f} m" if axle == "last axle" and off is not None else ""
                )
                rec.log(
                    path, rr.SeriesLines(names=[label], colors=[_colour(source)], widths=[width]), static=True
                )


def lateral_tab(results):
    """The "lateral measures" tab (None without lateral runs): the table above, per speed the
    pulse's yaw rate and the lane-change paths."""
    import rerun.blueprint as rrb

    shown = _shown(results)
    if not shown:
        return None
    columns = []
    for run in shown:
        segment, title = _case(results, run)
        columns.append(
            rrb.Vertical(
                # legends where the signals leave room: the pulse decays (right), the paths
                # start at rest on the left
                rrb.TimeSeriesView(
                    origin=entity_path("lateral", segment, "pulse"),
                    name=f"{title}: rearmost unit's yaw rate after the pulse [rad/s]",
                    plot_legend=rrb.PlotLegend(corner=rrb.Corner2D.RightTop),
                ),
                rrb.TimeSeriesView(
                    origin=entity_path("lateral", segment, "lane change"),
                    name=f"{title}: lane change, lateral position [m] (thin: steered axle)",
                    plot_legend=rrb.PlotLegend(corner=rrb.Corner2D.LeftTop),
                ),
            )
        )
    more = len(_runs(results)) - len(shown)
    table = rrb.TextDocumentView(
        origin="/lateral/table",
        name="lateral measures: predicted vs every engine"
        + (f" ({more} more speeds in the table)" if more else ""),
    )
    return rrb.Vertical(table, rrb.Horizontal(*columns), row_shares=[2, 3], name="lateral measures")
