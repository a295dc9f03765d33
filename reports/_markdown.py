"""``report.md`` of a batch: the verdicts first, the runs, then predicted vs continued vs simulated
tables, and plots.

The "Verdicts" section (``combistab.scenarios.Verdict``) says in its first lines how many
cross-checks passed, which failed (gated ones: ``combistab check DIR`` exits 3; findings about the
truncated theory: not gated), then lists every one with its tolerance, whose reasons follow the
table once each.

Every status renders (completed, diverged, timeout, inconclusive, failed, not_applicable: the
last four with their reason or error; a timed-out or inconclusive Fig. 5 run with the bracket it
reached and no comparison), and every result with validity flags
(``combistab.engines._validity``) shows them in a "model's range" column; a warning line under
the run counts says how many results are outside the model's range.
"""

from __future__ import annotations

import json
import math

from combistab.engines import ARTICULATION_LIMIT_RAD, Validity, branch_problems
from combistab.scenarios import loading_text, relative, speed_text, verdict_cells
from combistab.scenarios import verdict_summary as summary

from ._batch_results import trend


def validity_text(validity) -> str:
    """A stored validity document as a table cell: "inside", "OUTSIDE: ...", or "-" (not checked)."""
    if not validity:
        return "-"
    flags = Validity.from_document(validity)
    if flags.within_range is None:
        return "-"
    return "inside" if flags.within_range else "OUTSIDE: " + "; ".join(flags.problems())


def _outside(validity) -> bool:
    return validity_text(validity).startswith("OUTSIDE")


def _reason(run) -> str:
    return f"{run.status.replace('_', ' ')}: {run.reason}" if run.reason else run.status.replace("_", " ")


def _outside_count(results) -> int:
    """How many stored results carry a raised validity flag."""
    count = 0
    for run in results.runs:
        d = run.document
        if run.study == "simulate":
            count += _outside(d.get("validity"))
        elif run.study == "cycles" and run.status == "completed":
            count += bool(_cycles_outside(d.get("validity")))
        elif run.study == "fig5" and run.status == "completed":
            count += any(_case_outside(c) for e in d.get("engines") or [] for c in e.get("cases") or [])
        elif run.study == "predict" and run.status == "completed":
            count += any(
                _outside((o.get("validity") or {}).get("fold")) for o in (d.get("predictions") or {}).values()
            )
    return count


def _cycles_outside(validity) -> str:
    """A ``[cycles]`` run's stored validity as a cell: "" when every cycle is inside."""
    v = validity or {}
    outside = v.get("points_outside_range", v.get("points_beyond_limit")) or 0
    folds = v.get("folds_outside_range", v.get("folds_beyond_limit")) or 0
    if not outside and not folds:
        return ""
    why = branch_problems(v)
    return (
        f"OUTSIDE: {outside} cycles "
        f"({v.get('stable_points_outside_range', v.get('stable_points_beyond_limit', 0))} "
        f"stable), {folds} folds: " + "; ".join(why)
    )


def _case_outside(case) -> bool:
    """A Fig. 5 case outside the model's range: by its run's flags when stored (``validity``),
    else by its max |phi_1| against the articulation limit."""
    if case.get("validity"):
        return _outside(case["validity"])
    peak = case.get("max_phi_rad")
    return peak is not None and peak > ARTICULATION_LIMIT_RAD


def _number(value, spec: str = ".6f") -> str:
    return "-" if value is None else format(value, spec)


def _relative(value, reference) -> str:
    difference = relative(value, reference)
    return "-" if difference is None else f"{difference:+.2e}"


def _table(header: list[str], rows: list[list[str]]) -> list[str]:
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(row) + " |" for row in rows]
    return lines + [""]


def _loading(run, sweep) -> str:
    """The run's loading in words, by the sweep's label ("d1 = 0.50 m"; "-" without one)."""
    return loading_text(run, sweep)


def _cell(text: str) -> str:
    """Text safe in a Markdown table cell (a bare | would end the cell)."""
    return text.replace("|", "\\|")


def _failed_lines(verdicts) -> list[str]:
    """One line per failed check and loading: the failed count and the worst case's note."""
    groups: dict[tuple, list] = {}
    for v in verdicts:
        groups.setdefault((v.check, json.dumps(v.loading, sort_keys=True)), []).append(v)
    lines = []
    for group in groups.values():
        failed = [v for v in group if v.failed]
        if not failed:
            continue
        worst = max(failed, key=lambda v: math.inf if v.difference is None else abs(v.difference))
        where = f" ({worst.case})" if worst.case else ""
        count = f": {len(failed)} of {len(group)} fail, the worst{where}" if len(group) > 1 else where
        lines.append(f"- {'**FAIL**' if worst.gate else 'finding'}: {worst.check}{count}: {worst.note}")
    return ["Failed:", "", *lines, ""] if lines else []


def verdicts_markdown(verdicts) -> list[str]:
    """The "Verdicts" section: the counts and the gate, the failed checks, then every verdict."""
    lines = ["## Verdicts", ""]
    if not verdicts:
        return lines + ["No cross-checks in this batch (no two studies that compare).", ""]
    s = summary(verdicts)
    gate = "**FAILS** on " + "; ".join(s["gate_failed"]) if s["gate_failed"] else "passes"
    lines += [
        f"**{s['total']} cross-checks: {s['passed']} pass, {s['failed']} fail, {s['skipped']} skipped.** "
        f"The gate (precision checks: `combistab check DIR`, exit 3 on a miss) {gate}. "
        f"{len(s['findings'])} failed check(s) are findings about the truncated theory (not gated: "
        "it is only asymptotically right, so they mark where it stops holding). Every row: "
        "`verdicts.json`.",
        "",
    ]
    lines += _failed_lines(verdicts)
    reasons: dict[str, str] = {}
    rows = []
    for v in verdicts:
        cells = verdict_cells(v)
        if v.tolerance_why:
            mark = reasons.setdefault(v.tolerance_why, chr(ord("a") + len(reasons)))
            cells[5] += f" [{mark}]"
        rows.append([_cell(c) for c in cells])
    lines += _table(
        ["check", "case", "measured", "reference", "difference", "tolerance", "result", "note"], rows
    )
    lines += [f"[{mark}] {why}." for why, mark in reasons.items()]
    return lines + [""]


def report_markdown(results, plots: list[str], verdicts=(), sections=()) -> str:
    """The report's text; ``plots`` are PNG file names beside it; ``verdicts`` its cross-checks;
    ``sections`` further lines (other studies' sections) before the failed runs and the plots."""
    sweep = results.sweep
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
    verdicts = list(verdicts)
    lines += verdicts_markdown(verdicts)
    outside = _outside_count(results)
    if outside:
        lines += [
            f"**WARNING: {outside} result(s) are outside the model's range** (articulation past 30 deg, "
            "tyre slip past saturation, or a drive force the towing unit's wheels cannot transmit): "
            'see the "model\'s range" columns.',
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
                        _loading(run, sweep),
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
                        _prediction_range(d.get("validity")),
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
                "model's range",
            ],
            rows,
        )
    cycles = [r for r in results.of("cycles") if r.status == "completed"]
    if results.of("cycles"):
        lines += ["## Continuation (AUTO-07p) vs predicted", ""]
        rows = []
        for run in results.of("cycles"):
            if run.status != "completed":
                rows.append([_loading(run, sweep), _reason(run), "-", "-", "-", "-"])
        for run in cycles:
            d = run.document
            predicted = _predicted_critical(results, run)
            if not d.get("hopf_speeds_mps"):
                rows.append(
                    [
                        _loading(run, sweep),
                        "Hopf",
                        f"none: {d.get('branch_end') or '-'}",
                        _number(predicted),
                        "-",
                        "-",
                    ]
                )
            for speed in d.get("hopf_speeds_mps") or []:
                rows.append(
                    [
                        _loading(run, sweep),
                        "Hopf",
                        _number(speed),
                        _number(predicted),
                        _relative(speed, predicted),
                        "-",
                    ]
                )
            outside = _cycles_outside(d.get("validity"))
            if outside:
                points = len((d.get("branch") or {}).get("speed_mps") or [])
                rows.append([_loading(run, sweep), "cycle branch", f"{points} cycles", "-", "-", outside])
            predicted_fold = _predicted_fold(results, run)
            folds = d.get("folds") or []
            if not folds and predicted_fold is not None:
                rows.append(
                    [
                        _loading(run, sweep),
                        "fold of cycles",
                        "none on the branch",
                        _number(predicted_fold),
                        "-",
                        "-",
                    ]
                )
            # A predicted V_n is compared with AUTO's first fold along its branch from the Hopf
            # point (the one the normal form describes, as in the verdicts); the others stand alone.
            for k, fold in enumerate(folds):
                reference = predicted_fold if k == 0 else None
                rows.append(
                    [
                        _loading(run, sweep),
                        "fold of cycles",
                        _number(fold["speed_mps"]),
                        _number(reference),
                        _relative(fold["speed_mps"], reference),
                        validity_text(fold.get("validity")),
                    ]
                )
        lines += _table(
            ["loading", "point", "AUTO [m/s]", "predicted [m/s]", "AUTO / predicted - 1", "model's range"],
            rows,
        )
        amplitude_rows = []
        for run in cycles:
            amplitude_rows += _amplitude_rows(results, run, verdicts)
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
        unit = f" [{sweep.display_unit}]" if sweep.display_unit else ""

        def shown(raw: float) -> str:
            return f"{sweep.displayed(raw):.7f}"

        rows = []
        for run in gh_runs:
            d = run.document
            auto = (d.get("auto") or {}).get("generalized_hopf")
            for point in d["predicted"]:
                near = auto is not None and point is min(
                    d["predicted"], key=lambda q: abs(q["loading"] - auto["loading"])
                )
                difference = (auto["loading"] - point["loading"]) * sweep.scale if near else None
                rows.append(
                    [
                        sweep.name,
                        shown(point["loading"]),
                        f"{point['speed_mps']:.6f}",
                        shown(auto["loading"]) if near else "-",
                        f"{auto['speed_mps']:.6f}" if near else "-",
                        f"{difference:+.2e}" if near else "-",
                    ]
                )
            if not d["predicted"]:
                rows.append([sweep.name, "none in range", "-", "-", "-", "-"])
        lines += _table(
            [
                "loading",
                f"predicted K3 = 0 at{unit}",
                "V_c there [m/s]",
                f"AUTO GH at{unit}",
                "AUTO V [m/s]",
                f"AUTO - predicted{unit}",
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
                    [
                        _loading(run, sweep),
                        run.parameters.get("engine", "-"),
                        run.status,
                        "-",
                        "-",
                        "-",
                        run.reason,
                    ]
                )
                continue
            rows.append(
                [
                    _loading(run, sweep),
                    d["engine"],
                    _number(d["onset_speed_mps"]),
                    _number(d["uncertainty_mps"], ".1e"),
                    _number(d.get("predicted_speed_mps")),
                    _number(d.get("relative_difference"), "+.2e"),
                    f"{len(d.get('sigma_samples') or [])} runs, {run.wall_seconds:.1f} s",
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
            # timeout and inconclusive runs keep their bracket: shown, with the reason, no comparison.
            if not run.document.get("engines"):
                rows.append(
                    [
                        _loading(run, sweep),
                        run.parameters.get("engine", "-"),
                        "-",
                        _reason(run),
                        "-",
                        "-",
                        "-",
                        "-",
                    ]
                )
                continue
            d = run.document
            e = d["engines"][0]
            rel = e.get("relative_difference") or {}
            cases = e.get("cases") or []
            outcomes = ", ".join(
                f"({c['label']}) {c['outcome']}"
                + (
                    " "
                    + (
                        validity_text(c["validity"])
                        if c.get("validity")
                        else f"OUTSIDE: max phi_1 {c['max_phi_rad']:.3g} rad"
                    )
                    if _case_outside(c)
                    else ""
                )
                for c in cases
            )
            if run.status != "completed":  # its reason says why (and what to change)
                outcomes = f"{_reason(run)}; {outcomes or 'no cases run'}"
            elif not e.get("converged"):  # stored before unconverged runs became inconclusive
                runs = e.get("bisection_runs") or []
                last = runs[-1] if runs else None
                why = (
                    f"; last run {last['outcome']} at {_number(last.get('decided_at_s'), '.0f')} s"
                    if last
                    else ""
                )
                outcomes = f"NOT converged{why}; " + (outcomes or "no cases run")
            predicted = d.get("predicted_unstable_cycle_rad") or {}
            rows.append(
                [
                    _loading(run, sweep),
                    e.get("engine", "-"),
                    _number(d.get("speed_mps"), ".4f"),
                    f"{_number(e.get('threshold_rad'))} "
                    f"[{_number(e.get('decays_rad'))}, {_number(e.get('grows_rad'))}]",
                    " / ".join(_number(predicted.get(o)) for o in ("order3", "order5")),
                    _number(d.get("shooting_cycle_rad")),
                    " / ".join(
                        "-" if rel.get(k) is None else f"{rel[k]:+.2%}"
                        for k in ("order3", "order5", "shooting")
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
        lines += [
            "Outcome: what the angle that swings most (named in the next column) did after the first "
            "tenth of the run: decays, grows or steady; sigma: the growth rate of its envelope over "
            "the run's second half (> 0 growing); ends at: its envelope at the end [rad]. "
            "V - V_c: from the order-3 V_c of the run's loading.",
            "",
        ]
        rows = []
        for run in simulations:
            p, d = run.parameters, run.document
            disturbance = ", ".join(f"{k} = {v:g}" for k, v in (p.get("disturbance") or {}).items())
            speed = d.get("speed_mps", p.get("speed_mps"))
            critical = d.get("critical_speed_mps") or _predicted_critical(results, run)
            offset = p.get("speed_relative_to_critical_mps")
            if offset is None and speed is not None and critical is not None:
                offset = speed - critical
            shape = trend(run)
            rows.append(
                [
                    _loading(run, sweep),
                    p.get("engine", "-"),
                    _number(speed, "g"),
                    _number(offset, "+.3g"),
                    disturbance,
                    run.status.replace("_", " "),
                    shape.text(),
                    "-" if shape.peak is None else f"{shape.peak:.4g} ({shape.name})",
                    validity_text(d.get("validity")),
                    _cell(d.get("message") or run.reason),
                    f"{run.wall_seconds:.2f}",
                ]
            )
        lines += _table(
            [
                "loading",
                "engine",
                "V [m/s]",
                "V - V_c [m/s]",
                "disturbance",
                "status",
                "outcome",
                "max abs angle [rad]",
                "model's range",
                "message",
                "wall [s]",
            ],
            rows,
        )
    lines += list(sections)
    failed = [r for r in results.runs if r.status == "failed"]
    if failed:
        lines += ["## Failed runs (retried when the batch runs again)", ""]
        lines += [f"- {_run_words(r, sweep)}: {r.reason}" for r in failed] + [""]
    skipped = [r for r in results.runs if r.status == "not_applicable"]
    if skipped:
        lines += ["## Not applicable (kept; the study cannot apply to that loading)", ""]
        lines += [f"- {_run_words(r, sweep)}: {r.reason}" for r in skipped] + [""]
    if plots:
        lines += ["## Plots", ""]
        lines += [f"![{name}]({name})" for name in plots] + [""]
    return "\n".join(lines)


def _run_words(run, sweep) -> str:
    """A run in words, then its identifier (its file in ``runs/``): "d1 = 2.70 m, simulate, native,
    V = V_c - 2 m/s, run `<run_id>`"."""
    parts = [loading_text(run, sweep) if run.loading else "", run.study, run.parameters.get("engine", "")]
    if run.study == "simulate":
        parts.append(speed_text(run))
    if run.study == "fig5" and run.parameters.get("lambda_mps") is not None:
        parts.append(f"V = V_c {run.parameters['lambda_mps']:+g} m/s")
    return ", ".join(p for p in parts if p) + f", run `{run.run_id}`"


def _prediction_range(validity) -> str:
    """Where a prediction's cycles leave the model's range (its stored validity), as a cell."""
    if not validity:
        return "-"
    parts = []
    speed = validity.get("speed_at_limit_mps")
    if speed is not None and speed > 0:
        parts.append(f"cycles reach 30 deg at V = {speed:.2f} m/s (outside past it)")
    if _outside(validity.get("fold")):
        parts.append("fold " + validity_text(validity["fold"]))
    return "; ".join(parts) or "inside"


def _predicted(results, run, field: str, order: str):
    for p in results.of("predict"):
        if (
            p.status == "completed"
            and p.loading == run.loading
            and order in (p.document.get("predictions") or {})
        ):
            return p.document["predictions"][order][field]
    return None


def _predicted_critical(results, run):
    return _predicted(results, run, "critical_speed_mps", "order3") or _predicted(
        results, run, "critical_speed_mps", "order5"
    )


def _predicted_fold(results, run):
    return _predicted(results, run, "fold_speed_mps", "order5")


def _amplitude_rows(results, run, verdicts=()) -> list[list[str]]:
    """AUTO's cycles at V_c + the stored offsets (its labelled solutions) vs the order-3/5 predictions.

    Where the amplitude verdict of that offset says the two are not the same cycle (one on the
    branch born at the Hopf point, the other past a fold) the cell says so instead of a difference.
    """
    import numpy as np
    from combistab.scenarios import COMPARISON_OFFSETS_MPS

    critical = _predicted_critical(results, run)
    predict = next(
        (p for p in results.of("predict") if p.status == "completed" and p.loading == run.loading), None
    )
    labelled = run.document.get("labelled_cycles") or []
    if critical is None or predict is None or not labelled:
        return []
    loading, sweep = run.parameters.get("loading") or {}, results.sweep
    amplitude_verdicts = [v for v in verdicts if v.kind == "amplitude" and v.loading == loading]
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
        cells = []
        for o, p in zip((3, 5), predicted, strict=True):
            verdict = next(
                (
                    v
                    for v in amplitude_verdicts
                    if v.check.startswith(f"order-{o} ") and v.case.endswith(f"V - V_c = {offset:+g} m/s")
                ),
                None,
            )
            different = (
                verdict is not None and verdict.passed is None and "not the same cycle" in verdict.note
            )
            cells += [_number(p), "not the same cycle (a fold between)" if different else _relative(p, auto)]
        rows.append([_loading(run, sweep), f"{offset:+g}", f"{auto:.6f}", *cells])
    return rows
