"""A rerun recording (.rrd) of one run, for offline review in the rerun viewer.

Contents (time line ``sim_time``):

- ``/signals/articulation/phi_i`` [rad], ``/signals/states/<v, r, dphi_i>`` [m/s, rad/s];
- ``/signals/tyre_force/<unit>/<wheel>`` [N], ``/signals/slip_angle/<unit>/<wheel>`` [rad] and
  ``/signals/drive_force`` [N] when the run has outputs (wheels as ``tractor.axle0.L``);
- ``/top_view/<unit>``: the vehicle to scale in a frame that follows the towing unit's mass
  centre (so that a 1.4 km run stays in view; the pose is integrated from the states, heading
  from r, position from the mass-centre velocity): bodies ending at their hitches, drawbars,
  hitches, mass centres, wheels and their lateral tyre forces as arrows, and the outline at the
  largest articulation (:mod:`._vehicle_drawing`; drawn mirrored, the vehicle's left up on screen);
- ``/run``: a text summary (vehicle, engine, speed, status, message).

The viewer opens on the top view and the run's summary beside the articulation angles (their
axis fitted to the run), the tyre forces one view per unit, and the drive force.

Logged column-wise (one ``send_columns`` per entity), which takes milliseconds for 6001 rows.
The same numbers are written beside the recording as CSV, its columns named with their units
(``t_s``, ``phi_1_rad``, ``v_mps``, ``r_radps``, ``dphi_1_radps``, ``tyre_force_<wheel>_N``,
``slip_angle_<wheel>_rad``, ``drive_force_N``; ``.rrd`` files are only promised to open in the
next viewer version). Both files are written atomically (a temporary file in the same
folder, renamed into place once complete, with the mode the umask gives a new file): an
interrupted or failed write leaves the previous files, never half of one.
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
from combistab.scenarios import write_atomic

from ._vehicle_drawing import FORCE_ARROW_M_PER_N
from ._vehicle_drawing import unit_poses as unit_poses

STATE_UNITS = {"phi": "rad", "v": "mps", "r": "radps", "dphi": "radps"}
"""Unit suffix of each kind of state in CSV column names: articulation angles phi_i [rad],
lateral velocity v [m/s], yaw rate r and articulation rates dphi_i [rad/s]."""


def csv_column(state: str) -> str:
    """A state's CSV column: its name and unit, e.g. ``phi_1_rad``, ``v_mps``, ``dphi_1_radps``."""
    return f"{state}_{STATE_UNITS[state.split('_')[0]]}"


def csv_columns(result, tyre_names: list[str]) -> dict[str, np.ndarray]:
    """The CSV's columns by name, each (n_t,): ``t_s``, every state (:func:`csv_column`) and, when
    the run has outputs, ``tyre_force_<wheel>_N``, ``slip_angle_<wheel>_rad`` per wheel and
    ``drive_force_N``."""
    columns = {"t_s": result.t} | {csv_column(name): result.state(name) for name in result.states}
    if len(result.drive_force):
        columns |= {f"tyre_force_{n}_N": result.tyre_force[:, k] for k, n in enumerate(tyre_names)}
        columns |= {f"slip_angle_{n}_rad": result.slip_angle[:, k] for k, n in enumerate(tyre_names)}
        columns["drive_force_N"] = result.drive_force
    return columns


def write_csv(result, path: Path, tyre_names: list[str]) -> None:
    """The run's samples as CSV, one row per sample, the columns of :func:`csv_columns`.

    Written in place: :func:`write_run_recording` calls it on a temporary file."""
    columns = csv_columns(result, tyre_names)
    with open(path, "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(columns)
        writer.writerows(zip(*(np.asarray(c).tolist() for c in columns.values()), strict=True))


AXLE_COLOURS = {
    "blue": (31, 119, 180),
    "orange": (255, 127, 14),
    "green": (44, 160, 44),
    "red": (214, 39, 40),
    "purple": (148, 103, 189),
}
"""Colours of a unit's axles in the tyre-force views, front to rear (the right wheel lighter)."""


def wheel_rgb(wheel: str) -> tuple[int, int, int]:
    """A wheel's colour: its axle's (``tractor.axle1.L``: the second colour), lighter on the right."""
    from ._recording_colours import shade

    axle = int(wheel.split(".")[1].removeprefix("axle"))
    colour = list(AXLE_COLOURS.values())[axle % len(AXLE_COLOURS)]
    return shade(colour, 1) if wheel.endswith(".R") else colour


def axle_colour_words(n_axles: int) -> str:
    """The tyre-force view's legend in words: "axle0 blue, axle1 orange (R lighter)"."""
    names = list(AXLE_COLOURS)
    return ", ".join(f"axle{k} {names[k % len(names)]}" for k in range(n_axles)) + " (R lighter)"


def wheel_unit(wheel: str) -> str:
    """The unit a wheel name belongs to: ``tractor.axle0.L`` -> ``tractor``."""
    return wheel.split(".")[0]


def _blueprint(vehicle, result):
    """The viewer layout: the top view and the summary left; right, the articulation angles (their
    axis fitted to the run), then the tyre forces, one view per unit so that each legend has a few
    entries, in the corner the signals leave free (:func:`~._recording_cases.legend_corner`)."""
    import rerun.blueprint as rrb

    from ._recording_cases import entity_path, legend_corner
    from ._vehicle_drawing import view_bounds

    low, high, half_width = view_bounds(vehicle)
    angles = result.x[:, : len(vehicle.units) - 1]
    peak = float(np.max(np.abs(angles))) if len(result.t) else 0.0
    corner = legend_corner(result.t, angles)
    forces = [
        rrb.TimeSeriesView(
            origin=entity_path("signals", "tyre_force", unit.name),
            name=f"tyre lateral forces, {unit.name} [N]: " + axle_colour_words(len(unit.axles)),
            plot_legend=rrb.PlotLegend(visible=False),
        )
        for unit in vehicle.units
    ]
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(
                rrb.Spatial2DView(
                    origin="/top_view",
                    name=f"top view to scale, following the {vehicle.units[0].name} "
                    "(tyre forces 20 kN per m; grey: at the largest articulation)",
                    visual_bounds=rrb.VisualBounds2D(x_range=[low, high], y_range=[-half_width, half_width]),
                ),
                rrb.TextDocumentView(origin="/run", name="run"),
                row_shares=[3, 1],
            ),
            rrb.Vertical(
                rrb.TimeSeriesView(
                    origin="/signals/articulation",
                    name="articulation angles [rad]",
                    axis_y=rrb.ScalarAxis(range=(-1.1 * peak, 1.1 * peak)) if peak > 0 else None,
                    plot_legend=rrb.PlotLegend(corner=corner),
                ),
                *forces,
                rrb.TimeSeriesView(
                    origin="/signals/drive_force",
                    name="drive force [N]",
                    plot_legend=rrb.PlotLegend(visible=False),
                ),
                row_shares=[3, *([2] * len(forces)), 1],
            ),
            column_shares=[1, 1],
        ),
        collapse_panels=True,
    )


def thinned(result, every: int):
    """``result`` with every ``every``-th sample only (itself for 1): for what is drawn, not measured."""
    from dataclasses import replace

    if every <= 1:
        return result
    return replace(
        result,
        t=result.t[::every],
        x=result.x[::every],
        slip_angle=result.slip_angle[::every],
        tyre_force=result.tyre_force[::every],
        drive_force=result.drive_force[::every],
    )


def log_run(
    rec,
    vehicle,
    result,
    tyre_names: list[str],
    *,
    signals: str,
    top_view: str,
    articulation: str | None = None,
    colour=None,
    name: str = "",
    labels: bool = True,
    every: int = 1,
    parts: tuple[str, ...] = ("angles", "signals", "top view"),
) -> None:
    """Log one run's signals under ``signals`` and its moving top view under ``top_view``.

    The articulation angles go under ``articulation`` (default ``signals + "/articulation"``),
    so that a batch can gather the engines of one case in one view; the tyre forces and slip
    angles under ``signals/tyre_force/<unit>/<wheel>`` (and ``slip_angle``). With ``name``, every
    articulation angle is named ``name`` in the legend (one entry per engine, phi_2, phi_3 ...
    drawn in lighter shades of ``colour``), every other series ``name: <signal>``; without it, by
    its signal. Paths are already escaped entity paths. The articulation angles keep every
    sample; the rest (other states, tyre signals, drive force, top view) only every ``every``-th,
    which a batch of long runs uses to stay small. ``parts`` says what to log of "angles", "signals"
    (the other states, tyre signals, drive force) and "top view" (a batch logs what its overview
    shows first).

    ``result`` is a :class:`~combistab.engines.RunResult` (or anything with its fields).
    """
    import rerun as rr

    from ._recording_cases import escape
    from ._recording_colours import shade
    from ._vehicle_drawing import log_vehicle

    prefix = f"{name}: " if name else ""
    articulation = articulation or f"{signals}/articulation"
    thin = thinned(result, every)
    for state in result.states:
        is_angle = state.startswith("phi_")
        if ("angles" if is_angle else "signals") not in parts:
            continue
        source = result if is_angle else thin
        path = f"{articulation if is_angle else signals + '/states'}/{state}"
        rec.send_columns(
            path,
            indexes=[rr.TimeColumn("sim_time", duration=source.t)],
            columns=rr.Scalars.columns(scalars=source.state(state)),
        )
        index = int(state.split("_")[1]) - 1 if is_angle else 0
        style = {"colors": [shade(colour, index)]} if colour is not None else {}
        rec.log(
            path,
            rr.SeriesLines(names=[(name or state) if is_angle else prefix + state], **style),
            static=True,
        )
    times = [rr.TimeColumn("sim_time", duration=thin.t)]
    has_outputs = len(thin.drive_force) == len(thin.t) and len(thin.t) > 0
    if has_outputs and "signals" in parts:
        for k, wheel in enumerate(tyre_names):
            for kind, values in (("tyre_force", thin.tyre_force), ("slip_angle", thin.slip_angle)):
                path = f"{signals}/{kind}/{escape(wheel_unit(wheel))}/{escape(wheel)}"
                rec.send_columns(path, indexes=times, columns=rr.Scalars.columns(scalars=values[:, k]))
                rec.log(
                    path,
                    rr.SeriesLines(names=[prefix + wheel.split(".", 1)[-1]], colors=[wheel_rgb(wheel)]),
                    static=True,
                )
        rec.send_columns(
            f"{signals}/drive_force", indexes=times, columns=rr.Scalars.columns(scalars=thin.drive_force)
        )
        rec.log(f"{signals}/drive_force", rr.SeriesLines(names=[prefix + "drive force"]), static=True)
    if len(thin.t) and "top view" in parts:
        log_vehicle(rec, vehicle, thin, top_view, colour=colour, labels=labels)


def run_summary(vehicle, result) -> str:
    """A short Markdown summary of one run."""
    return (
        f"# {vehicle.name}\n\nengine **{result.engine}** at {result.speed_mps:g} m/s: "
        f"**{result.status.value}**\n\n"
        f"{result.message}\n\nwall {result.wall_seconds:.3f} s; cost {result.cost}\n\n"
        "Top view: to scale, in a frame that follows the towing unit's mass centre; tyre forces as arrows "
        f"({1 / FORCE_ARROW_M_PER_N / 1000:g} kN per m)."
    )


def _write_rrd(vehicle, result, path: Path, tyre_names: list[str]) -> None:
    """The recording of one run, complete in ``path`` when this returns."""
    import rerun as rr

    rec = rr.RecordingStream("combistab", recording_id=f"{vehicle.name}-{result.engine}-{result.speed_mps:g}")
    rec.save(path, default_blueprint=_blueprint(vehicle, result))
    from ._recording_colours import engine_rgb

    log_run(
        rec,
        vehicle,
        result,
        tyre_names,
        signals="/signals",
        top_view="/top_view",
        colour=engine_rgb(result.engine),
    )
    rec.log(
        "/run", rr.TextDocument(run_summary(vehicle, result), media_type=rr.MediaType.MARKDOWN), static=True
    )
    # flush() waits until the batched data is in the file; disconnect() closes the file sink,
    # writing the RRD footer (the file's size changes then and not after: measured with 0.46).
    rec.flush()
    rec.disconnect()


def write_run_recording(vehicle, result, path: str | Path, tyre_names: list[str]) -> tuple[Path, Path]:
    """Write ``path`` (.rrd) and ``path`` with suffix .csv for one run, each atomically (module
    docstring); returns both paths."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    csv_path = path.with_suffix(".csv")
    write_atomic(path, lambda temporary: _write_rrd(vehicle, result, temporary, tyre_names))
    write_atomic(csv_path, lambda temporary: write_csv(result, temporary, tyre_names))
    return path, csv_path
