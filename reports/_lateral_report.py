"""The report of a ``[lateral]`` study: the ISO 14791 / PBS measures, predicted against measured.

Plots (PNG, beside report.md): the damping ratio over speed (the least eigenvalue damping as a
curve, the peak-ratio damping of the linear model and of each engine as points, V_c and the PBS
level marked), rearward amplification over frequency (the linear steady-state gain ratio per
speed, the single-sine peak ratios at its frequency as points) and the lane-change paths (the
steered and the last axle, per speed). The markdown section tabulates every measure per speed,
states the PBS levels the model can decide, and says why eigenvalue and peak-ratio damping differ.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from combistab.scenarios import loading_text

from ._markdown import _table
from ._plots import ENGINE_COLOURS, ONSET_MARKERS, _figure, _save

LINEAR_COLOUR = "black"
MAX_PATH_PANELS = 6
"""Lane-change panels drawn at most (the speeds nearest 100 km/h first); the table has every speed."""


def lateral_runs(results):
    """Lateral runs with a document (completed, or with some engine's run not completed), in the
    batch's order."""
    return [r for r in results.of("lateral") if r.document.get("yaw_damping")]


def nearest_rule_speed(runs, count: int):
    """The ``count`` runs nearest the rules' 100 km/h, in speed order (what fits a figure)."""
    runs = sorted(runs, key=lambda r: abs(r.document["speed_mps"] - 100 / 3.6))[:count]
    return sorted(runs, key=lambda r: r.document["speed_mps"])


def speed_words(run) -> str:
    """A lateral run's speed in words: "100 km/h"."""
    return f"{3.6 * run.document['speed_mps']:.0f} km/h"


def _loading_words(run, sweep) -> str:
    """The run's loading in words, "" without one."""
    text = loading_text(run, sweep)
    return "" if text in ("", "-") else text


def _sources(run) -> list[str]:
    return [name for name in run.document["yaw_damping"] if name != "linear"]


def _damping(run, source: str):
    """The peak-ratio damping of ``source`` in ``run`` (None where it has none)."""
    return (run.document["yaw_damping"].get(source) or {}).get("damping_ratio")


def _marker(source: str) -> dict:
    """The plot style of a source's measured point: an open circle for the linear model, and one
    shape per engine that stays visible where the engines agree to 1e-7 on top of each other."""
    if source == "linear":
        return {"marker": "o", "mfc": "none", "linestyle": "none", "color": LINEAR_COLOUR}
    return {
        "marker": ONSET_MARKERS.get(source, "x"),
        "markersize": 9,
        "linestyle": "none",
        "color": ENGINE_COLOURS.get(source, "tab:red"),
    }


def _by_loading(runs):
    groups: dict[tuple, list] = {}
    for run in runs:
        groups.setdefault(tuple(sorted((run.parameters.get("loading") or {}).items())), []).append(run)
    return [sorted(group, key=lambda r: r.document["speed_mps"]) for group in groups.values()]


def damping_over_speed(results, path: Path) -> Path | None:
    """Damping ratio over speed: predicted (curve, linear peak ratio) and measured (engines)."""
    runs = lateral_runs(results)
    if not runs:
        return None
    plt, figure, axes = _figure(size=(8.0, 5.0))
    ax = axes[0][0]
    zero_damping = []
    for group in _by_loading(runs):
        label = _loading_words(group[0], results.sweep)
        suffix = f" ({label})" if label else ""
        arrays = group[0].arrays()
        if "damping_curve_speed_mps" in arrays:
            ax.plot(
                3.6 * arrays["damping_curve_speed_mps"],
                arrays["damping_curve_ratio"],
                color=LINEAR_COLOUR,
                label="least eigenvalue damping (linear)" + suffix,
            )
        speeds = np.array([3.6 * r.document["speed_mps"] for r in group])
        for source in ["linear", *_sources(group[0])]:  # a source without a figure at a speed: no point
            values = [_damping(r, source) for r in group]
            shown = [(s, v) for s, v in zip(speeds, values, strict=True) if v is not None]
            if shown:
                name = "linear model" if source == "linear" else source
                ax.plot(*zip(*shown, strict=True), **_marker(source), label=f"peak ratio, {name}" + suffix)
        zero = group[0].document.get("zero_damping_speed_mps")
        if zero is not None:
            zero_damping.append(zero)
    low, high = ax.get_xlim()
    for zero in zero_damping:
        if low <= 3.6 * zero <= high:
            ax.axvline(3.6 * zero, color="tab:red", linestyle=":", label="zero-damping speed V_c")
    limit = runs[0].document["pbs"]["yaw_damping"]["limit"]
    ax.axhline(limit, color="tab:gray", linestyle="--", label="PBS level (at 100 km/h)")
    title = "Yaw damping: eigenvalues vs PBS peak ratio after a pulse steer"
    off = [z for z in zero_damping if not low <= 3.6 * z <= high]
    if off:
        title += "\n" + ", ".join(f"V_c = {3.6 * z:.0f} km/h" for z in off) + " (beyond the plot)"
    ax.set(xlabel="speed [km/h]", ylabel="damping ratio", title=title)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    return _save(plt, figure, path)


def rearward_amplification(results, path: Path) -> Path | None:
    """Rearward amplification: linear gain ratio over frequency, single-sine peak ratios as points."""
    runs = lateral_runs(results)
    if not runs:
        return None
    plt, figure, axes = _figure(size=(8.0, 5.0))
    ax = axes[0][0]
    colours = plt.get_cmap("viridis")(np.linspace(0.0, 0.9, len(runs)))
    for run, colour in zip(runs, colours, strict=True):
        document = run.document
        speed = speed_words(run)
        label = _loading_words(run, results.sweep)
        speed += f", {label}" if label else ""
        response = document["frequency_response"]
        ax.plot(
            response["frequency_hz"],
            response["gain_ratio"],
            color=colour,
            label=f"steady-state gain ratio, {speed}",
        )
        ra = document["rearward_amplification"]
        frequency = ra["frequency_hz"]
        for source in ["linear", *_sources(run)]:
            if ra.get(source) is not None:
                # the linear point in the speed's colour, so that it names its curve
                style = _marker(source) | ({"color": colour} if source == "linear" else {})
                ax.plot([frequency], [ra[source]], **style)
    ax.plot([], [], **_marker("linear"), label="single sine, linear model (transient peak ratio)")
    for engine in _sources(runs[0]):
        ax.plot([], [], **_marker(engine), label=f"single sine, {engine}")
    ax.set(
        xlabel="steer frequency [Hz]",
        ylabel="rearmost unit / steered axle lateral acceleration",
        title="Rearward amplification (the transient peak ratio is not the steady-state gain)",
    )
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    return _save(plt, figure, path)


def lane_change_paths(results, path: Path) -> Path | None:
    """The lane change: the steered and the last axle's lateral position over time, per speed."""
    runs = lateral_runs(results)
    if not runs:
        return None
    runs = nearest_rule_speed(runs, MAX_PATH_PANELS)
    columns = min(3, len(runs))
    rows = (len(runs) + columns - 1) // columns
    plt, figure, axes = _figure(rows, columns, size=(4.2 * columns, 3.4 * rows))
    for k, run in enumerate(runs):
        ax = axes[k // columns][k % columns]
        arrays = run.arrays()
        t = arrays.get("lane_t_s")
        if t is None:
            continue
        for source in ["linear", *_sources(run)]:
            if f"{source}_lane_last_y_m" not in arrays:
                continue
            colour = LINEAR_COLOUR if source == "linear" else ENGINE_COLOURS.get(source, "tab:red")
            ax.plot(t, arrays[f"{source}_lane_steered_y_m"], "--", color=colour, linewidth=0.8)
            ax.plot(t, arrays[f"{source}_lane_last_y_m"], color=colour, linewidth=1.0, label=source)
        off = run.document["offtracking_m"]
        title = f"{3.6 * run.document['speed_mps']:.0f} km/h: offtracking " + ", ".join(
            f"{name} {value:.2f} m" for name, value in off.items() if value is not None
        )
        ax.set_title(title, fontsize=8)
        ax.set(xlabel="t [s]", ylabel="lateral position [m]")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, title="last axle (solid), steered axle (dashed)", title_fontsize=7)
    for k in range(len(runs), rows * columns):
        axes[k // columns][k % columns].axis("off")
    return _save(plt, figure, path)


LATERAL_PLOTS = {
    "lateral_damping.png": damping_over_speed,
    "lateral_rearward_amplification.png": rearward_amplification,
    "lateral_lane_change.png": lane_change_paths,
}
"""File name -> plot function of a lateral study, in the order the report shows them."""


def _value(value, spec=".3f") -> str:
    return "-" if value is None else format(value, spec)


def _pbs_cell(judged: dict, key: str) -> str:
    """A PBS judgement as a table cell, with the source it comes from: "pass (native)", "FAIL
    (native)", "2 (native)", "none (native)" (no level met), "not judged" (scaled manoeuvres),
    "-" (nothing measured it)."""
    value = judged.get("value", judged.get("value_m"))
    if value is None:
        return "-"
    if "not judged" in judged["note"]:
        return "not judged"
    verdict = judged[key]
    if key == "passes":
        return f"{'pass' if verdict else 'FAIL'} ({judged['from']})"
    return f"{'none' if verdict is None else verdict} ({judged['from']})"


def lateral_markdown(results) -> list[str]:
    """The report's lateral section (empty without lateral runs)."""
    runs = lateral_runs(results)
    if not runs:
        return []
    engines = _sources(runs[0])
    lines = ["## Lateral measures (ISO 14791 / PBS)", ""]
    first = runs[0].document["manoeuvres"]
    lines += [
        f"Manoeuvres: {first['pulse']['name']} (yaw damping); {first['single_sine']['name']} (rearward "
        f"amplification); {first['lane_change']['name']} (offtracking). Every engine is driven by the "
        "same steer angles as the linear prediction.",
        "",
    ]
    header = ["speed [km/h]", "loading", "eigenvalue damping", "peak ratio: linear"]
    header += [f"peak ratio: {e}" for e in engines]
    header += ["RA: linear"] + [f"RA: {e}" for e in engines]
    header += ["offtracking [m]: linear"] + [f"offtracking: {e}" for e in engines]
    header += ["engines agree to", "PBS yaw damping >= 0.15", "PBS offtracking level"]
    rows = []
    for run in runs:
        d = run.document
        row = [f"{3.6 * d['speed_mps']:.1f}", _loading_words(run, results.sweep) or "-"]
        row += [_value(d["damping_ratio_min"])] + [_value(_damping(run, s)) for s in ["linear", *engines]]
        row += [_value(d["rearward_amplification"].get(s)) for s in ["linear", *engines]]
        row += [_value(d["offtracking_m"].get(s)) for s in ["linear", *engines]]
        agreement = [v for v in d["agreement"].values() if v is not None]
        row.append(f"{max(agreement):.1e}" if agreement else "-")
        row += [_pbs_cell(d["pbs"]["yaw_damping"], "passes"), _pbs_cell(d["pbs"]["offtracking"], "level")]
        rows.append(row)
    lines += _table(header, rows)
    zero = runs[0].document["zero_damping_speed_mps"]
    lines += [
        "",
        "- Zero-damping speed (= V_c): "
        + ("none in the searched range" if zero is None else f"{zero:.3f} m/s ({3.6 * zero:.1f} km/h)")
        + ".",
        "- Eigenvalue damping is that of the least damped mode; the PBS peak ratio reads the yaw rate "
        "of each unit after a pulse, where every mode responds at once: with close modes the peaks "
        "beat, and the two differ. The linear model's own "
        "peak ratio shows how much of a difference is the rule and how much the nonlinear tyres.",
        "- Rearward amplification: the PBS limit is 5.7 x the static rollover threshold, which a "
        "model without roll cannot give: not judged. RA here is the rearmost unit's mass centre over "
        "the steered axle (PBS weights roll-coupled units by m h).",
        "- The PBS levels apply at 100 km/h; rows at other speeds are shown for the trend.",
        "",
    ]
    noted = [(run, note) for run in runs for note in run.document.get("notes") or []]
    if noted:
        lines += ["Notes (a null figure, a run outside the model's range, an unstable speed):", ""]
        lines += [f"- {3.6 * run.document['speed_mps']:.1f} km/h: {note}" for run, note in noted] + [""]
    return lines
