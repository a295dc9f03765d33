"""PNG plots of a batch (matplotlib, Agg backend), reproducing the paper's kinds of figures.

Each function takes :class:`~._batch_results.BatchResults` and a path, writes one PNG and
returns the path (or, for pages, the list of paths), or returns None when the batch has nothing
to plot for it (runs that failed, do not apply, or stopped before their first sample are left
out of a plot, never crash it; the report lists them). The articulation limit of the model
(30 degrees, ``engines._validity``) is drawn as a dashed line where amplitudes or angles are
plotted:

- :func:`stability_boundary` (Figs 3 and 6): V_c over the varied loading, subcritical and
  supercritical parts marked, the order-5 fold and the bistable band, K3, the engines' onsets;
- :func:`amplitude_branches` (Figs 4 and 7): limit-cycle amplitude over V of phi_1 (of the
  articulation that swings most, on a long chain whose phi_1 hardly moves), from the
  normal form at orders 3 and 5, AUTO-07p's branch, shooting and the engines' Fig. 5 thresholds
  (every loading: overlaid, or one panel each for a sweep);
- :func:`fig5_histories` (Fig. 5): phi_1(t) of the three cases per engine, with the threshold;
- :func:`simulation_histories`: every simulated case, engines overlaid, on as many pages
  (``simulations.png``, ``simulations_2.png``, ...) as it takes;
- :func:`eigenvalue_loci`: the eigenvalues of A(V) of every loading, V_c marked.

Loadings are named by the sweep's label (``combistab.scenarios.loading_text``), never the raw key.

:func:`run_plot` plots one run (``combistab simulate --png FILE``).
"""

from __future__ import annotations

import textwrap
from pathlib import Path

import numpy as np
from combistab.engines import ARTICULATION_LIMIT_RAD
from combistab.scenarios import loading_text, speed_text, write_atomic

from ._batch_results import trend

ENGINE_COLOURS = {
    "native": "tab:blue",
    "exudyn": "tab:orange",
    "mujoco": "tab:green",
    "truncated": "tab:gray",
    "truncated5": "tab:purple",
}
"""Engine name -> matplotlib colour, used by the plots and (as RGB) by the recordings."""


def _figure(rows: int = 1, columns: int = 1, size=(8.0, 5.0)):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(rows, columns, figsize=size, squeeze=False)
    return plt, figure, axes


def _save(plt, figure, path: Path) -> Path:
    figure.tight_layout()
    figure.savefig(path, dpi=PLOT_DPI)
    plt.close(figure)
    return path


def _order(run, *orders: str) -> dict | None:
    """The first of ``orders`` a completed predict run has (its prediction document), or None."""
    predictions = run.document.get("predictions") or {}
    return next((predictions[o] for o in orders if o in predictions), None)


ONSET_MARKERS = {"native": "x", "exudyn": "+", "mujoco": "1"}
"""Each engine's marker (onsets, thresholds): different shapes, so that engines agreeing to 1e-6
stay visible on top of each other."""


def stability_boundary(results, path: Path) -> Path | None:
    """V_c over the loading (sub/supercritical marked), the order-5 fold speed V_n and the bistable
    band between them (a subcritical Hopf point: the straight line and a large cycle coexist), each
    engine's onset, the generalized-Hopf points and, on a second axis, K3 (its zero: where the Hopf
    point changes kind)."""
    predictions = [r for r in results.of("predict") if r.status == "completed" and r.loading]
    if len(predictions) < 2:
        return None
    sweep = results.sweep
    plt, figure, axes = _figure(size=(9.0, 5.5))
    ax = axes[0, 0]
    values = np.array([sweep.displayed(r.loading[1]) for r in predictions])
    order3 = [_order(r, "order3", "order5") for r in predictions]
    speeds = np.array(
        [np.nan if d["critical_speed_mps"] is None else d["critical_speed_mps"] for d in order3]
    )
    kinds = [d["hopf"] for d in order3]
    ax.plot(values, speeds, "k-", lw=1, label="predicted V_c")
    for kind, marker in (("subcritical", "o"), ("supercritical", "s")):
        mask = np.array([k == kind for k in kinds])
        if mask.any():
            ax.plot(values[mask], speeds[mask], marker, ms=4, mfc="none", color="k", ls="none", label=kind)
    stable = [
        (value, d["speed_range_mps"][1])
        for value, d in zip(values, order3, strict=True)
        if d["critical_speed_mps"] is None and not d.get("unstable_at_lowest_speed")
    ]
    if stable:  # no V_c in the searched range: drawn at its top, never left out
        ax.plot(
            *np.transpose(stable), "^", color="0.4", ls="none", label="no V_c: stable up to the range's top"
        )
    order5 = [_order(r, "order5") for r in predictions]
    folds = np.array(
        [np.nan if d is None or d.get("fold_speed_mps") is None else d["fold_speed_mps"] for d in order5]
    )
    if np.isfinite(folds).any():
        ax.plot(values, folds, "--", color="tab:purple", lw=1.2, label="order-5 fold V_n")
        low, high = np.fmin(folds, speeds), np.fmax(folds, speeds)
        ax.fill_between(
            values,
            low,
            high,
            where=np.isfinite(folds) & np.isfinite(speeds),
            color="tab:purple",
            alpha=0.12,
            label="bistable band, order 5 (V_n to V_c)",
        )
    auto_folds = [
        (sweep.displayed(r.loading[1]), r.document["folds"][0]["speed_mps"])
        for r in results.of("cycles")
        if r.status == "completed" and r.loading and r.document.get("folds")
    ]
    if auto_folds:  # the first fold along AUTO's branch from the Hopf point (what V_n predicts)
        ax.plot(*np.transpose(auto_folds), "v", color="tab:purple", ls="none", label="AUTO-07p first fold")
    for engine in dict.fromkeys(r.parameters["engine"] for r in results.of("onset")):
        runs = [
            r
            for r in results.of("onset")
            if r.status == "completed" and r.loading and r.parameters["engine"] == engine
        ]
        if runs:
            ax.plot(
                [sweep.displayed(r.loading[1]) for r in runs],
                [r.document["onset_speed_mps"] for r in runs],
                ONSET_MARKERS.get(engine, "x"),
                color=ENGINE_COLOURS.get(engine),
                ms=9,
                mew=1.5,
                ls="none",
                label=f"onset, {engine}",
            )
    for run in [r for r in results.of("generalized_hopf") if r.status == "completed"]:
        for point in run.document["predicted"]:
            ax.plot(
                sweep.displayed(point["loading"]),
                point["speed_mps"],
                "*",
                color="tab:red",
                ms=12,
                label="generalized Hopf (K3 = 0), predicted",
            )
        auto = (run.document.get("auto") or {}).get("generalized_hopf")
        if auto:
            ax.plot(
                sweep.displayed(auto["loading"]),
                auto["speed_mps"],
                "+",
                color="k",
                ms=14,
                mew=2,
                label="generalized Hopf, AUTO-07p",
            )
    ax.set_xlabel(sweep.axis_label)
    ax.set_ylabel("speed [m/s]")
    ax.set_title(f"{results.name}: stability boundary", fontsize=10)
    ax.grid(alpha=0.3)
    k3 = np.array([np.nan if d.get("K3") is None else d["K3"] for d in order3])
    handles, labels = ax.get_legend_handles_labels()
    if np.isfinite(k3).any():
        twin = ax.twinx()
        (line,) = twin.plot(
            values, k3, "-.", color="tab:brown", lw=1.0, label="K3 (right axis; < 0 supercritical)"
        )
        twin.axhline(0, color="tab:brown", lw=0.6, alpha=0.6)
        twin.set_ylabel("K3", color="tab:brown")
        handles, labels = [*handles, line], [*labels, line.get_label()]
    unique = dict(zip(labels, handles, strict=True))
    # Beside the axes: a legend never covers the curves.
    ax.legend(unique.values(), unique.keys(), fontsize=7, loc="upper left", bbox_to_anchor=(1.12, 1.0))
    return _save(plt, figure, path)


MAX_OVERLAID_LOADINGS = 5
"""Up to this many loadings share one amplitude-branch panel; more get one panel each."""
PANEL_COLUMNS = 3
"""Columns of small multiples (amplitude branches per loading)."""
MAX_PANELS = 12
"""Up to this many loadings get a panel each; more share one panel, coloured by the loading."""


def _loading_key(run):
    return tuple(run.parameters.get("loading", {}).items())


def _key_text(results, loading: tuple) -> str:
    """A loading key (``_loading_key``) in words, by the sweep's label."""
    return loading_text(dict(loading), results.sweep)


def amplitude_branches(results, path: Path) -> Path | None:
    """Limit-cycle amplitudes over V of every loading (none left out): overlaid with a legend up
    to MAX_OVERLAID_LOADINGS, one small panel each up to MAX_PANELS, else overlaid in one panel
    coloured by the loading."""
    predictions = [r for r in results.of("predict") if r.status == "completed"]
    cycles = [r for r in results.of("cycles") if r.status == "completed"]
    thresholds = [r for r in results.of("fig5") if r.status == "completed"]
    if not predictions and not cycles:
        return None
    loadings = list(dict.fromkeys(_loading_key(r) for r in [*predictions, *cycles, *thresholds]))
    runs = (predictions, cycles, thresholds)
    angle = _widest_articulation(predictions)
    if len(loadings) <= MAX_OVERLAID_LOADINGS:
        plt, figure, axes = _figure(size=(9.0, 5.5))
        ax = axes[0, 0]
        palette = ["tab:red", "tab:blue", "tab:green", "tab:purple", "tab:brown"]
        for index, loading in enumerate(loadings):
            _draw_branches(
                ax, results, runs, loading, single=len(loadings) == 1, colour=palette[index], angle=angle
            )
        _branch_axes(ax, angle)
        ax.set_title(f"{results.name}: limit-cycle amplitude", fontsize=10)
        _unique_legend(ax, fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
        return _save(plt, figure, path)
    if len(loadings) > MAX_PANELS:
        return _branches_coloured(results, runs, loadings, angle, path)
    rows = -(-len(loadings) // PANEL_COLUMNS)
    plt, figure, axes = _figure(rows, PANEL_COLUMNS, size=(4.2 * PANEL_COLUMNS, 3.2 * rows + 0.8))
    for ax, loading in zip(axes.flat, loadings, strict=False):
        _draw_branches(ax, results, runs, loading, single=True, colour="tab:red", angle=angle)
        _branch_axes(ax, angle)
        ax.set_title(_key_text(results, loading), fontsize=9)
    for ax in list(axes.flat)[len(loadings) :]:
        ax.set_visible(False)
    handles, labels = [], []
    for ax in axes.flat:
        more_handles, more_labels = ax.get_legend_handles_labels()
        handles, labels = handles + more_handles, labels + more_labels
    unique = dict(zip(labels, handles, strict=True))
    figure.legend(unique.values(), unique.keys(), fontsize=8, loc="lower center", ncol=4)
    figure.suptitle(f"{results.name}: limit-cycle amplitude, one panel per loading ({len(loadings)})")
    figure.tight_layout(rect=(0, 0.08, 1, 0.97))
    figure.savefig(path, dpi=PLOT_DPI)
    plt.close(figure)
    return path


def _branches_coloured(results, runs, loadings, angle: int, path: Path) -> Path:
    """Every loading's branches in one panel, coloured by the loading (a colour bar, not a legend
    of loadings): a long sweep (fig3_boundary's 100 loadings) stays one readable figure."""
    import matplotlib

    sweep = results.sweep
    values = [sweep.displayed(dict(loading).get(sweep.key, 0.0)) for loading in loadings]
    norm = matplotlib.colors.Normalize(min(values), max(values))
    cmap = matplotlib.colormaps["viridis"]
    plt, figure, axes = _figure(size=(10.0, 5.5))
    ax = axes[0, 0]
    for loading, value in zip(loadings, values, strict=True):
        colour = cmap(norm(value))
        _draw_branches(ax, results, runs, loading, single=False, colour=colour, angle=angle, tagged=False)
    _branch_axes(ax, angle)
    figure.colorbar(matplotlib.cm.ScalarMappable(norm=norm, cmap=cmap), ax=ax, label=sweep.axis_label)
    ax.set_title(f"{results.name}: limit-cycle amplitude, all {len(loadings)} loadings", fontsize=10)
    handles, labels = ax.get_legend_handles_labels()
    styles = {}  # the line styles in black: the colour is the loading's (the colour bar)
    for handle, label in zip(handles, labels, strict=True):
        colour = handle.get_color() if label.startswith(("limit", "threshold")) else "k"
        styles[label] = matplotlib.lines.Line2D(
            [],
            [],
            ls=handle.get_linestyle(),
            marker=handle.get_marker(),
            lw=handle.get_linewidth(),
            color=colour,
        )
    ax.legend(styles.values(), styles.keys(), fontsize=7, loc="upper left")
    return _save(plt, figure, path)


def _branch_axes(ax, angle: int = 0) -> None:
    ax.axhline(ARTICULATION_LIMIT_RAD, color="tab:red", ls="--", lw=0.8, label="limit of the model (30 deg)")
    ax.set_xlabel("forward speed V [m/s]")
    ax.set_ylabel(f"amplitude of phi_{angle + 1} [rad]" + (" (swings most)" if angle else ""))
    ax.set_ylim(0, min(ax.get_ylim()[1], 1.6))  # past ~pi/2 the branches are jackknifes, not sway
    ax.grid(alpha=0.3)


def _unique_legend(ax, **options) -> None:
    handles, labels = ax.get_legend_handles_labels()
    unique = dict(zip(labels, handles, strict=True))
    ax.legend(unique.values(), unique.keys(), **options)


def _widest_articulation(predictions) -> int:
    """The index of the articulation whose predicted cycles swing most over the batch (0: phi_1;
    on a long chain the critical mode lives in the rear angles, phi_1 hardly moves)."""
    peaks = None
    for run in predictions:
        for name, values in run.arrays().items():
            if name.endswith("_branch_amplitude_rad") and np.isfinite(values).any():
                peak = np.nanmax(np.where(np.isfinite(values), values, np.nan), axis=(0, 1))
                peaks = peak if peaks is None else np.fmax(peaks, peak)
    return 0 if peaks is None else int(np.nanargmax(peaks))


def _draw_branches(
    ax, results, runs, loading, *, single: bool, colour, angle: int = 0, tagged: bool = True
) -> None:
    """One loading's branches of articulation ``angle`` (0: phi_1): the normal form (order 3 in
    grey and 5 in black when ``single``, else the highest order in ``colour``), AUTO-07p's branch
    and, for phi_1 (what they measure), shooting and the Fig. 5 thresholds."""
    predictions, cycles, thresholds = runs
    tag = "" if single or not tagged else f" ({_key_text(results, loading)})"
    auto_colour = "tab:red" if single else colour
    for run in [r for r in predictions if _loading_key(r) == loading]:
        arrays = run.arrays()
        # Overlaid loadings show their highest order only (order 3 where the batch has no order 5).
        has_order5 = "order5_branch_speed_mps" in arrays
        for order, line_colour in (
            (3, "0.55" if single or has_order5 else colour),
            (5, "k" if single else colour),
        ):
            if f"order{order}_branch_speed_mps" not in arrays or (order == 3 and not single and has_order5):
                continue
            speeds = arrays[f"order{order}_branch_speed_mps"]
            branch = arrays[f"order{order}_branch_amplitude_rad"][:, :, angle]  # [unstable, stable]
            for b, (style, kind) in enumerate((("--", "unstable"), ("-", "stable"))):
                if np.isfinite(branch[:, b]).any():
                    label = f"normal form order {order}, {kind}{tag}"
                    ax.plot(speeds, branch[:, b], style, color=line_colour, lw=1.0, label=label)
    for run in [r for r in cycles if _loading_key(r) == loading]:
        branch = run.document.get("branch") or {}  # None: no Hopf point in the range
        speeds = np.asarray(branch.get("speed_mps", []), dtype=float)
        if not len(speeds):
            continue
        amplitude = np.asarray(list(branch["amplitude_rad"].values())[angle], dtype=float)
        stable = np.asarray(branch["stable"], dtype=bool)
        for mask, style, kind in ((stable, "-", "stable"), (~stable, ":", "unstable")):
            if mask.any():
                ax.plot(
                    speeds,
                    np.where(mask, amplitude, np.nan),
                    style,
                    color=auto_colour,
                    lw=2.2,
                    label=f"AUTO-07p, {kind}{tag}",
                )
    for run in [r for r in thresholds if _loading_key(r) == loading and angle == 0]:
        document = run.document
        speed = document.get("speed_mps")
        if speed is None:
            continue
        if document.get("shooting_cycle_rad"):
            ax.plot(
                speed,
                document["shooting_cycle_rad"],
                "D",
                color="tab:purple",
                mfc="none",
                label=f"shooting{tag}",
            )
        for engine in document.get("engines") or []:
            if engine.get("threshold_rad") is not None:
                name = engine["engine"]
                ax.plot(
                    speed,
                    engine["threshold_rad"],
                    ONSET_MARKERS.get(name, "x"),
                    color=ENGINE_COLOURS.get(name),
                    ms=10,
                    mew=1.5,
                    label=f"threshold {name}{tag}",
                )


def fig5_histories(results, path: Path) -> Path | None:
    runs = [r for r in results.of("fig5") if r.status == "completed" and _fig5_cases(r)]
    if not runs:
        return None
    plt, figure, axes = _figure(len(runs), 1, size=(9.0, 2.8 * len(runs)))
    for ax, run in zip(axes[:, 0], runs, strict=True):
        arrays = run.arrays()
        engine = run.document["engines"][0]
        threshold = engine.get("threshold_rad")
        peak = 0.0
        for case in _fig5_cases(run):
            label = case["label"]
            t, x = arrays[f"case_{label}_t"], arrays[f"case_{label}_x"]
            ax.plot(t, x[:, 0], lw=0.8, label=f"({label}) {case['amplitude_rad']:.4f} rad: {case['outcome']}")
            peak = max(peak, float(np.max(np.abs(x[:, 0]))))
        for sign in (1, -1):
            if threshold is not None:
                ax.axhline(sign * threshold, color="k", ls=":", lw=0.8)
            if peak > ARTICULATION_LIMIT_RAD:
                ax.axhline(sign * ARTICULATION_LIMIT_RAD, color="tab:red", ls="--", lw=0.8)
        ax.set_ylim(-1.05 * peak, 1.05 * peak)
        ax.set_title(
            f"{engine['engine']} at V = V_c {run.document.get('lambda_mps', float('nan')):+g} m/s: "
            f"threshold {threshold if threshold is not None else float('nan'):.5f} rad (dotted)"
            + ("; red dashed: limit of the model" if peak > ARTICULATION_LIMIT_RAD else ""),
            fontsize=9,
        )
        ax.set_ylabel("phi_1 [rad]")
        ax.legend(fontsize=7, loc="upper right")
        ax.grid(alpha=0.3)
    axes[-1, 0].set_xlabel("time [s]")
    return _save(plt, figure, path)


def _fig5_cases(run) -> list[dict]:
    """The Fig. 5 cases of a stored run that have samples to plot."""
    engines = run.document.get("engines") or []
    if not engines:
        return []
    arrays = run.arrays()
    return [
        c
        for c in engines[0].get("cases") or []
        if len(arrays.get(f"case_{c['label']}_t", ())) and len(arrays.get(f"case_{c['label']}_x", ()))
    ]


def sampled(run) -> bool:
    """Whether a stored simulate run has at least one sample (a run that timed out or failed
    before its first sample, or does not apply, has none)."""
    arrays = run.arrays()
    return "t" in arrays and "x" in arrays and len(arrays["t"]) > 0


PANELS_PER_PAGE = 12
"""Simulated cases per page of ``simulations.png`` (6 rows of 2); further cases go on
``simulations_2.png``, ``simulations_3.png``, ...: every case is drawn."""


def _simulation_case(run) -> str:
    """The case a simulate run belongs to (its parameters but the engine's), as a sortable key."""
    p = run.parameters
    return repr(sorted((k, repr(v)) for k, v in p.items() if k not in ("engine", "budget_s")))


def page_paths(path: Path, pages: int) -> list[Path]:
    """``path`` for the first page, then ``<stem>_2<suffix>``, ``<stem>_3<suffix>``, ..."""
    return [path] + [path.with_name(f"{path.stem}_{k}{path.suffix}") for k in range(2, pages + 1)]


def simulation_histories(results, path: Path, *, per_page: int = PANELS_PER_PAGE) -> list[Path] | None:
    """The widest-swinging articulation of every simulated case over time, the engines overlaid
    (with the linear envelope of phi_1, clipped to the runs' range, where phi_1 is the angle
    shown), one panel per case, :data:`PANELS_PER_PAGE` a page: ``simulations.png``, then
    ``simulations_2.png``, ... Pages of an earlier, longer report are removed."""
    runs = [r for r in results.of("simulate") if sampled(r)]
    for stale in path.parent.glob(f"{path.stem}_*{path.suffix}"):
        if stale.stem.removeprefix(f"{path.stem}_").isdigit():
            stale.unlink()
    if not runs:
        return None
    groups: dict[str, list] = {}
    for run in runs:
        groups.setdefault(_simulation_case(run), []).append(run)
    keys = list(groups)
    pages = [keys[k : k + per_page] for k in range(0, len(keys), per_page)]
    written = []
    for number, (page, page_path) in enumerate(zip(pages, page_paths(path, len(pages)), strict=True), 1):
        columns = 1 if len(page) <= 3 else 2
        rows = -(-len(page) // columns)
        plt, figure, axes = _figure(rows, columns, size=(11.5 if columns == 1 else 19.0, 2.5 * rows + 0.6))
        for ax, key in zip(axes.flat, page, strict=False):
            _draw_case(ax, results, groups[key])
        for ax in list(axes.flat)[len(page) :]:
            ax.set_visible(False)
        for ax in axes[-1]:
            ax.set_xlabel("time [s]")
        shown = sum(len(p) for p in pages[: number - 1])
        figure.suptitle(
            f"{results.name}: simulated cases {shown + 1} to {shown + len(page)} of {len(keys)}"
            + (f" (page {number} of {len(pages)})" if len(pages) > 1 else ""),
            fontsize=10,
        )
        figure.tight_layout(rect=(0, 0, 1, 0.98))
        figure.savefig(page_path, dpi=PLOT_DPI)
        plt.close(figure)
        written.append(page_path)
    return written


def _draw_case(ax, results, runs) -> None:
    """One simulated case: each engine's history of the angle that swings most in the first run."""
    first = runs[0]
    name = trend(first).name
    peak = 0.0
    for run in runs:
        arrays = run.arrays()
        states = run.document.get("states") or []
        column = states.index(name) if name in states else 0
        y = arrays["x"][:, column]
        peak = max(peak, float(np.max(np.abs(y))))
        engine = run.parameters["engine"]
        outside = (run.document.get("validity") or {}).get("within_range") is False
        shape = trend(run)
        rate = "" if shape.sigma_per_s is None else f", sigma {shape.sigma_per_s:+.3g} 1/s"
        label = f"{engine}: {shape.word}{rate}" + (", outside the model's range" if outside else "")
        ax.plot(arrays["t"], y, lw=0.8, color=ENGINE_COLOURS.get(engine), label=label)
    arrays = first.arrays()
    if "predicted_envelope" in arrays and name == "phi_1":
        envelope = np.clip(arrays["predicted_envelope"], 0.0, 1.2 * peak)  # never rescales the view
        for sign in (1, -1):
            ax.plot(
                arrays["t"],
                sign * envelope,
                ":",
                color="0.4",
                lw=0.8,
                label="linear envelope (clipped)" if sign > 0 else None,
            )
    ax.set_ylim(-1.2 * peak, 1.2 * peak)
    if peak > ARTICULATION_LIMIT_RAD:
        for sign in (1, -1):
            ax.axhline(sign * ARTICULATION_LIMIT_RAD, color="tab:red", ls="--", lw=0.8)
    p = first.parameters
    disturbance = ", ".join(f"{k} = {v:g}" for k, v in (p.get("disturbance") or {}).items())
    where = [loading_text(first, results.sweep) if p.get("loading") else "", speed_text(first), disturbance]
    ax.set_title("; ".join(w for w in where if w), fontsize=8)
    ax.set_ylabel(f"{name} [rad]" if name.startswith("phi_") else f"{name} [rad/s]")
    ax.legend(fontsize=6, loc="upper left", bbox_to_anchor=(1.01, 1.0))  # beside: never over a curve
    ax.grid(alpha=0.3)


def eigenvalue_loci(results, path: Path) -> Path | None:
    """Eigenvalues of A(V) of every loading: the largest real part over V (V_c where it crosses 0,
    marked) and the loci in the complex plane, one colour per loading."""
    predictions = [
        r for r in results.of("predict") if r.status == "completed" and "eigenvalues" in r.arrays()
    ]
    if not predictions:
        return None
    import matplotlib

    plt, figure, axes = _figure(1, 2, size=(12.0, 5.0))
    colours = matplotlib.colormaps["viridis"](np.linspace(0.0, 0.9, len(predictions)))
    low = high = 0.0
    for run, colour in zip(predictions, colours, strict=True):
        arrays = run.arrays()
        speeds, values = arrays["eigenvalue_speed_mps"], arrays["eigenvalues"]
        label = loading_text(run, results.sweep) if run.loading else "bundled loading"
        axes[0, 0].plot(speeds, values.real.max(axis=1), "-", color=colour, lw=1.2, label=label)
        axes[0, 1].plot(values.real.ravel(), values.imag.ravel(), ".", color=colour, ms=1.5)
        low, high = min(low, float(values.real.min())), max(high, float(values.real.max()))
        prediction = _order(run, "order3", "order5") or {}
        if prediction.get("critical_speed_mps") is not None:
            axes[0, 0].plot(prediction["critical_speed_mps"], 0.0, "o", color=colour, mfc="none", ms=7)
            if prediction.get("frequency_rad_s"):  # the pair on the imaginary axis at V_c
                omega = prediction["frequency_rad_s"]
                axes[0, 1].plot([0.0, 0.0], [omega, -omega], "o", color=colour, mfc="none", ms=7, ls="none")
    axes[0, 0].plot([], [], "o", color="k", mfc="none", label="V_c (predicted)")
    axes[0, 0].axhline(0, color="k", lw=0.8)
    axes[0, 0].set_xlabel("V [m/s]")
    axes[0, 0].set_ylabel("largest Re lambda [1/s]")
    axes[0, 0].set_title(f"{results.name}: eigenvalues of A(V), {len(predictions)} loading(s)", fontsize=10)
    axes[0, 1].axvline(0, color="k", lw=0.8)
    axes[0, 1].set_xlabel("Re lambda [1/s]")
    axes[0, 1].set_ylabel("Im lambda [rad/s]")
    axes[0, 1].set_xlim(max(low, -10), high + 0.5)
    axes[0, 1].set_title("loci over the speed range (colours as left; o: +-i omega at V_c)", fontsize=9)
    for ax in axes[0]:
        ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=7, loc="best", ncol=1 if len(predictions) <= 8 else 2)
    return _save(plt, figure, path)


PLOTS = {
    "stability_boundary.png": stability_boundary,
    "amplitude_branches.png": amplitude_branches,
    "fig5_histories.png": fig5_histories,
    "simulations.png": simulation_histories,
    "eigenvalues.png": eigenvalue_loci,
}
"""File name -> plot function, in the order the report shows them."""


PLOT_DPI = 110
"""Resolution of every PNG [dots per inch]."""
RUN_PLOT_SIZE_IN = (9.0, 8.0)
"""Size of the plot of one run [in]: 990 x 880 pixels at :data:`PLOT_DPI`."""


def run_plot(vehicle, result, path: Path, tyre_names: list[str]) -> Path:
    """One run (``combistab simulate --png FILE``) as a PNG, written atomically: the articulation
    angles [rad] (the model's 30-degree limit dashed where they pass it), the lateral velocity
    v [m/s], the yaw and articulation rates [rad/s] and, when the run has outputs, the tyres'
    lateral forces [kN]; the title says engine, speed, status and the validity flags."""
    has_outputs = len(result.drive_force) == len(result.t) and len(result.t) > 0
    plt, figure, axes = _figure(4 if has_outputs else 3, 1, size=RUN_PLOT_SIZE_IN)
    angles = [n for n in result.states if n.startswith("phi_")]
    rates = ["r", *(n for n in result.states if n.startswith("dphi_"))]
    panels = [(angles, "articulation [rad]"), (["v"], "lateral velocity v [m/s]"), (rates, "rates [rad/s]")]
    for ax, (names, label) in zip(axes[:, 0], panels, strict=False):
        for name in names:
            ax.plot(result.t, result.state(name), lw=0.9, label=name)
        ax.set_ylabel(label)
        if names:  # beside the panel: a legend never covers a curve
            ax.legend(fontsize=7, loc="center left", bbox_to_anchor=(1.01, 0.5))
    peaks = {n: float(np.max(np.abs(result.state(n)))) for n in angles if len(result.t)}
    widest = max(peaks, key=peaks.get, default=None)  # the angle that swings most
    peak = peaks.get(widest, 0.0)
    if peak > ARTICULATION_LIMIT_RAD:
        for sign in (1, -1):
            axes[0, 0].axhline(sign * ARTICULATION_LIMIT_RAD, color="tab:red", ls="--", lw=0.8)
        axes[0, 0].set_title("red dashed: limit of the model (30 deg)", fontsize=8)
    if has_outputs:
        ax = axes[3, 0]
        for k, name in enumerate(tyre_names):
            ax.plot(result.t, result.tyre_force[:, k] / 1e3, lw=0.7, label=name)
        ax.set_ylabel("tyre lateral force [kN]")
        # Ten wheels a column, so that a road train's legend stays beside its panel.
        ax.legend(fontsize=6, loc="center left", bbox_to_anchor=(1.01, 0.5), ncol=-(-len(tyre_names) // 10))
    for ax in axes[:, 0]:
        ax.grid(alpha=0.3)
    axes[-1, 0].set_xlabel("time [s]")
    flags = result.validity.text() if result.validity is not None else ""
    figure.suptitle(
        f"{vehicle.name}: {result.engine} at {result.speed_mps:g} m/s: {result.status.value}"
        + (f", max |{widest}| {peak:.4g} rad" if widest else "")
        + ("\n" + textwrap.fill(flags, 130) if flags else ""),
        fontsize=9,
    )
    figure.tight_layout()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    write_atomic(path, lambda temporary: figure.savefig(temporary, format="png", dpi=PLOT_DPI))
    plt.close(figure)
    return path
