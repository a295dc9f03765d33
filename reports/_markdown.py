"""``report.md`` of a batch: the runs, then predicted vs continued vs simulated tables, and plots."""

from __future__ import annotations


def _number(value, spec: str = ".6f") -> str:
    return "-" if value is None else format(value, spec)


def _relative(value, reference) -> str:
    if value is None or not reference:
        return "-"
    return f"{(value - reference) / reference:+.2e}"


def _table(header: list[str], rows: list[list[str]]) -> list[str]:
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(row) + " |" for row in rows]
    return lines + [""]


def _loading(run) -> str:
    return "-" if run.loading is None else f"{run.loading[0]} = {run.loading[1]:g}"


def report_markdown(results, plots: list[str]) -> str:
    """The report's text; ``plots`` are PNG file names beside it."""
    lines = [f"# {results.name}", ""]
    if results.description:
        lines += [results.description, ""]
    statuses: dict[str, int] = {}
    for run in results.runs:
        statuses[run.status] = statuses.get(run.status, 0) + 1
    lines += [
        f"{len(results.runs)} runs: " + ", ".join(f"{n} {s}" for s, n in sorted(statuses.items())) + ".",
        "Rebuild with `combistab report " + str(results.out_dir) + "` (no rerun).",
        "",
    ]
    predictions = [r for r in results.of("predict") if r.status == "completed"]
    if predictions:
        lines += ["## Predictions (normal form of the truncated equations)", ""]
        rows = []
        for run in predictions:
            for order, d in sorted(run.document["predictions"].items()):
                rows.append(
                    [
                        _loading(run),
                        order.removeprefix("order"),
                        _number(d["critical_speed_mps"])
                        if d["critical_speed_mps"] is not None
                        else (
                            "unstable throughout {:g} to {:g} m/s"
                            if d["unstable_at_lowest_speed"]
                            else "stable in {:g} to {:g} m/s"
                        ).format(*d["speed_range_mps"]),
                        _number(d["frequency_rad_s"], ".5f"),
                        _number(d["growth_slope_per_m"], ".6g"),
                        d["hopf"] or "-",
                        _number(d["K3"], ".6g"),
                        _number(d.get("K5"), ".6g"),
                        _number(d.get("fold_speed_mps"), ".4f"),
                    ]
                )
        lines += _table(
            [
                "loading",
                "order",
                "V_c [m/s]",
                "omega [rad/s]",
                "dsigma/dV [1/m]",
                "Hopf",
                "K3",
                "K5",
                "V_n [m/s]",
            ],
            rows,
        )
    cycles = [r for r in results.of("cycles") if r.status == "completed"]
    if cycles:
        lines += ["## Continuation (AUTO-07p) vs predicted", ""]
        rows = []
        for run in cycles:
            d = run.document
            predicted = _predicted_critical(results, run)
            for speed in d.get("hopf_speeds_mps", []):
                rows.append(
                    [_loading(run), "Hopf", _number(speed), _number(predicted), _relative(speed, predicted)]
                )
            predicted_fold = _predicted_fold(results, run)
            folds = d.get("folds", [])
            if not folds and predicted_fold is not None:
                rows.append(
                    [_loading(run), "fold of cycles", "none on the branch", _number(predicted_fold), "-"]
                )
            # A predicted V_n is compared with the nearest fold only; AUTO's other folds stand alone.
            nearest = (
                min(range(len(folds)), key=lambda k: abs(folds[k]["speed_mps"] - predicted_fold))
                if folds and predicted_fold is not None
                else None
            )
            for k, fold in enumerate(folds):
                reference = predicted_fold if k == nearest else None
                rows.append(
                    [
                        _loading(run),
                        "fold of cycles",
                        _number(fold["speed_mps"]),
                        _number(reference),
                        _relative(fold["speed_mps"], reference),
                    ]
                )
        lines += _table(["loading", "point", "AUTO [m/s]", "predicted [m/s]", "AUTO / predicted - 1"], rows)
        amplitude_rows = []
        for run in cycles:
            amplitude_rows += _amplitude_rows(results, run)
        if amplitude_rows:
            lines += [
                "Amplitude of phi_1 [rad] at V_c + offset: the smallest cycle the normal form predicts "
                "there vs AUTO-07p's first cycle at that speed along its branch from the Hopf point "
                "(past a fold of AUTO's branch the two need not be the same cycle):",
                "",
            ]
            lines += _table(
                [
                    "loading",
                    "V - V_c [m/s]",
                    "AUTO",
                    "order 3",
                    "order 3 / AUTO - 1",
                    "order 5",
                    "order 5 / AUTO - 1",
                ],
                amplitude_rows,
            )
    gh_runs = [r for r in results.of("generalized_hopf") if r.status == "completed"]
    if gh_runs:
        lines += ["## Generalized-Hopf point (K3 = 0): predicted vs AUTO-07p", ""]
        rows = []
        for run in gh_runs:
            d = run.document
            auto = (d.get("auto") or {}).get("generalized_hopf")
            for point in d["predicted"]:
                near = auto is not None and point is min(
                    d["predicted"], key=lambda q: abs(q["loading"] - auto["loading"])
                )
                rows.append(
                    [
                        d["key"],
                        f"{point['loading']:.7f}",
                        f"{point['speed_mps']:.6f}",
                        f"{auto['loading']:.7f}" if near else "-",
                        f"{auto['speed_mps']:.6f}" if near else "-",
                        f"{auto['loading'] - point['loading']:+.2e}" if near else "-",
                    ]
                )
            if not d["predicted"]:
                rows.append([d["key"], "none in range", "-", "-", "-", "-"])
        lines += _table(
            [
                "key",
                "predicted K3 = 0 at (value of the key)",
                "V_c there [m/s]",
                "AUTO GH at",
                "AUTO V [m/s]",
                "AUTO - predicted (key's units)",
            ],
            rows,
        )
    onsets = [r for r in results.of("onset")]
    if onsets:
        lines += ["## Simulated onset speed vs predicted V_c", ""]
        rows = []
        for run in onsets:
            d = run.document
            if run.status != "completed":
                rows.append(
                    [_loading(run), run.parameters["engine"], "failed", "-", "-", "-", d.get("error", "")]
                )
                continue
            rows.append(
                [
                    _loading(run),
                    d["engine"],
                    _number(d["onset_speed_mps"]),
                    _number(d["uncertainty_mps"], ".1e"),
                    _number(d["predicted_speed_mps"]),
                    f"{d['relative_difference']:+.2e}",
                    f"{len(d['sigma_samples'])} runs, {run.wall_seconds:.1f} s",
                ]
            )
        lines += _table(
            ["loading", "engine", "onset [m/s]", "+-", "V_c [m/s]", "onset / V_c - 1", "cost"], rows
        )
    fig5 = results.of("fig5")
    if fig5:
        lines += ["## Fig. 5: disturbance threshold vs the unstable limit cycle (amplitude of phi_1)", ""]
        rows = []
        for run in fig5:
            if run.status != "completed":
                error = run.document.get("error", "")
                rows.append([_loading(run), run.parameters["engine"], "-", "failed", "-", "-", "-", error])
                continue
            d = run.document
            e = d["engines"][0]
            rel = e["relative_difference"]
            outcomes = ", ".join(f"({c['label']}) {c['outcome']}" for c in e["cases"])
            if not e["converged"]:
                last = e["bisection_runs"][-1] if e["bisection_runs"] else None
                why = f"; last run {last['outcome']} at {last['decided_at_s']:.0f} s" if last else ""
                outcomes = f"NOT converged{why} (lengthen duration_s); " + (outcomes or "no cases run")
            rows.append(
                [
                    _loading(run),
                    e["engine"],
                    f"{d['speed_mps']:.4f}",
                    f"{e['threshold_rad']:.6f} [{e['decays_rad']:.6f}, {e['grows_rad']:.6f}]",
                    " / ".join(_number(d["predicted_unstable_cycle_rad"][o]) for o in ("order3", "order5")),
                    _number(d["shooting_cycle_rad"]),
                    " / ".join(
                        "-" if rel[k] is None else f"{rel[k]:+.2%}" for k in ("order3", "order5", "shooting")
                    ),
                    outcomes,
                ]
            )
        lines += _table(
            [
                "loading",
                "engine",
                "V [m/s]",
                "threshold [rad] (bracket)",
                "predicted o3 / o5 [rad]",
                "shooting [rad]",
                "threshold / (o3, o5, shooting) - 1",
                "cases",
            ],
            rows,
        )
    simulations = results.of("simulate")
    if simulations:
        lines += ["## Simulations", ""]
        rows = []
        for run in simulations:
            p, d = run.parameters, run.document
            disturbance = ", ".join(f"{k} = {v:g}" for k, v in p["disturbance"].items())
            peak = d.get("max_abs", {}).get("phi_1") if run.status != "failed" else None
            rows.append(
                [
                    _loading(run),
                    p["engine"],
                    f"{p['speed_mps']:g}",
                    disturbance,
                    run.status,
                    _number(peak, ".5f"),
                    d.get("message", d.get("error", "")),
                    f"{run.wall_seconds:.2f}",
                ]
            )
        lines += _table(
            [
                "loading",
                "engine",
                "V [m/s]",
                "disturbance",
                "status",
                "max abs phi_1 [rad]",
                "message",
                "wall [s]",
            ],
            rows,
        )
    failed = [r for r in results.runs if r.status == "failed"]
    if failed:
        lines += ["## Failed runs (retried when the batch runs again)", ""]
        lines += [f"- `{r.run_id}`: {r.document.get('error', '')}" for r in failed] + [""]
    if plots:
        lines += ["## Plots", ""]
        lines += [f"![{name}]({name})" for name in plots] + [""]
    return "\n".join(lines)


def _predicted(results, run, field: str, order: str):
    for p in results.of("predict"):
        if p.status == "completed" and p.loading == run.loading and order in p.document["predictions"]:
            return p.document["predictions"][order][field]
    return None


def _predicted_critical(results, run):
    return _predicted(results, run, "critical_speed_mps", "order3") or _predicted(
        results, run, "critical_speed_mps", "order5"
    )


def _predicted_fold(results, run):
    return _predicted(results, run, "fold_speed_mps", "order5")


def _amplitude_rows(results, run) -> list[list[str]]:
    """AUTO's cycles at V_c + the stored offsets (its labelled solutions) vs the order-3/5 predictions."""
    import numpy as np
    from combistab.scenarios._run_execution import COMPARISON_OFFSETS_MPS

    critical = _predicted_critical(results, run)
    predict = next(
        (p for p in results.of("predict") if p.status == "completed" and p.loading == run.loading), None
    )
    labelled = run.document.get("labelled_cycles") or []
    if critical is None or predict is None or not labelled:
        return []
    arrays = predict.arrays()
    rows = []
    offsets = arrays.get("comparison_offsets_mps", np.array(COMPARISON_OFFSETS_MPS))
    for k, offset in enumerate(offsets):
        # The first labelled cycle at that speed along the branch: the one nearest the Hopf point.
        matches = [c for c in labelled if abs(c["speed_mps"] - (critical + offset)) <= 1e-6 * critical]
        predicted = []
        for o in (3, 5):
            values = arrays.get(f"order{o}_hopf_cycle_at_offsets_rad")
            predicted.append(None if values is None or not np.isfinite(values[k, 0]) else float(values[k, 0]))
        if not matches or predicted == [None, None]:
            continue
        auto = next(iter(matches[0]["amplitude_rad"].values()))
        rows.append(
            [_loading(run), f"{offset:+g}", f"{auto:.6f}"]
            + [x for p in predicted for x in (_number(p), _relative(p, auto))]
        )
    return rows
