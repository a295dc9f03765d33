"""Sweeps in the report (issue 14, items 2, 3 and 5): loadings by their label, simulations at each
loading's own V_c + offset, and every run drawn (pages, small multiples), none left out silently."""

from __future__ import annotations

import json
import re
import textwrap

import pytest
from combistab.scenarios import InputFileError, bundled_vehicle
from combistab.scenarios._batch import run_batch
from combistab.scenarios._scenario import load_scenario

KEY = "units[1].cm_x_m"
VALUES = [-7.2, -7.0, -6.8, -6.596, -6.4, -5.0]
"""Six loadings (d1 = 0.5 to 2.7 m): more than one amplitude panel holds; -5.0 (2.7 m) has no V_c
below 60 m/s, so its runs at V_c + offset do not apply."""


def _scenario(folder, simulate: str) -> str:
    path = folder / "sweep.toml"
    path.write_text(
        textwrap.dedent(
            f"""
            name = "sweep"
            vehicle = "{bundled_vehicle()}"
            [vary]
            key = "{KEY}"
            values = {VALUES}
            label = "d1 [m] (semitrailer mass centre ahead of its axle)"
            offset = 7.7
            [predict]
            orders = [3]
            [simulate]
            engines = ["native"]
            {simulate}
            duration_s = 5.0
            [outputs]
            recording = false
            """
        )
    )
    return path


@pytest.fixture(scope="module")
def sweep_batch(tmp_path_factory):
    """6 loadings: predictions, native at 24 m/s and at V_c -+ 1 m/s (about 10 s)."""
    folder = tmp_path_factory.mktemp("sweep")
    scenario = load_scenario(
        _scenario(folder, "speeds_mps = [24.0]\nspeeds_relative_to_critical_mps = [-1.0, 1.0]")
    )
    out = folder / "out"
    summary = run_batch(scenario, out, jobs=1, progress=None)
    return scenario, out, summary


def test_relative_speeds_run_at_each_loadings_own_critical_speed(sweep_batch):
    from combistab.derive import predict
    from combistab.scenarios import load_vehicle

    _, out, summary = sweep_batch
    assert summary.total == 6 * (1 + 3) and summary.failed == 0
    record = json.loads((out / "runs" / f"simulate__{KEY}=-6.8__native__V=Vc+1__d0.json").read_text())
    critical = predict(load_vehicle(bundled_vehicle(), overrides={KEY: -6.8}), order=3).critical.speed_mps
    assert record["status"] == "completed"
    assert "speed_mps" not in record["parameters"]  # resolved when the run executes
    # The same order-3 V_c as the loading's prediction (the same code, the same range): exact.
    assert record["document"]["critical_speed_mps"] == critical
    assert record["document"]["speed_mps"] == critical + 1.0
    # No V_c below 60 m/s: a kept, not-applicable run that says why (never a silent omission).
    stable = json.loads((out / "runs" / f"simulate__{KEY}=-5__native__V=Vc-1__d0.json").read_text())
    assert stable["status"] == "not_applicable"
    assert "no V_c to run at V_c - 1 m/s: stable throughout 1 to 60 m/s" in stable["document"]["reason"]


def test_a_batch_at_relative_speeds_resumes_without_rerunning(sweep_batch):
    scenario, out, _ = sweep_batch
    again = run_batch(scenario, out, jobs=1, progress=None)
    assert again.skipped == again.total


@pytest.mark.parametrize(
    ("simulate", "problem"),
    [
        (
            "",
            r"simulate\.speeds_mps: \"\(missing\)\": required: speeds_mps = .* or speeds_relative_to_critical_mps",
        ),
        (
            "speeds_relative_to_critical_mps = [0.0, -0.0]",
            r"simulate\.speeds_relative_to_critical_mps\[1\]: -0\.0: repeats .*\[0\]",
        ),
        (
            "speeds_relative_to_critical_mps = 2",
            r"simulate\.speeds_relative_to_critical_mps: 2: must be an array",
        ),
    ],
)
def test_relative_speeds_are_validated_with_file_key_and_rule(tmp_path, simulate, problem):
    path = _scenario(tmp_path, simulate)
    with pytest.raises(InputFileError, match=re.escape(str(path)) + ": " + problem):
        load_scenario(path)


def test_fixed_and_relative_speeds_combine_with_readable_run_ids(tmp_path):
    scenario = load_scenario(
        _scenario(tmp_path, "speeds_mps = [24.0]\nspeeds_relative_to_critical_mps = [-2, 0]")
    )
    ids = [r.run_id for r in scenario.runs() if r.study == "simulate"][:3]
    assert ids == [f"simulate__{KEY}=-7.2__native__V={v}__d0" for v in ("24", "Vc-2", "Vc+0")]


def _table(report: str, heading: str) -> list[str]:
    """The body rows of the first table after ``heading``."""
    lines = report.split(heading, 1)[1].splitlines()
    start = next(k for k, line in enumerate(lines) if line.startswith("|"))
    end = next((k for k in range(start, len(lines)) if not lines[k].startswith("|")), len(lines))
    return lines[start + 2 : end]  # past the header and its rule


def test_tables_name_loadings_by_the_label_and_show_speed_and_offset(sweep_batch):
    from combistab.reports import build_report

    _, out, _ = sweep_batch
    build_report(out, recording=False)
    report = (out / "report.md").read_text()
    assert KEY + " =" not in report  # the raw key is in run file names only, never as a loading
    predictions = _table(report, "## Predictions")
    assert [row.split(" | ")[0] for row in predictions] == [
        "| d1 = 0.50 m",
        "| d1 = 0.70 m",
        "| d1 = 0.90 m",
        "| d1 = 1.104 m",
        "| d1 = 1.30 m",
        "| d1 = 2.70 m",
    ]
    rows = {tuple(c.strip() for c in row.split("|")[1:5]) for row in _table(report, "## Simulations")}
    record = json.loads((out / "runs" / f"simulate__{KEY}=-6.8__native__V=Vc-1__d0.json").read_text())
    # loading, engine, V (6 digits), V - V_c (the offset asked for)
    assert ("d1 = 0.90 m", "native", f"{record['document']['speed_mps']:g}", "-1") in rows
    header = report.split("## Simulations", 1)[1].splitlines()
    assert any("| outcome |" in line for line in header[:8])
    # The loading without a V_c: its runs listed in words with their reason.
    assert (
        f"- d1 = 2.70 m, simulate, native, V = V_c - 1 m/s, run `simulate__{KEY}=-5__native__V=Vc-1__d0`: no V_c"
        in report
    )


def test_every_simulated_case_is_drawn_on_pages_and_every_loading_in_the_branch_plot(sweep_batch):
    from combistab.reports._batch_results import load_batch
    from combistab.reports._plots import amplitude_branches, simulation_histories

    _, out, _ = sweep_batch
    results = load_batch(out)
    # 6 loadings at 24 m/s + 5 with a V_c at 2 offsets = 16 cases with samples: 5 pages of 4.
    pages = simulation_histories(results, out / "cases.png", per_page=4)
    assert [p.name for p in pages] == ["cases.png", "cases_2.png", "cases_3.png", "cases_4.png"]
    assert all(p.stat().st_size > 0 for p in pages)
    # A shorter report later removes the pages it no longer has.
    assert [p.name for p in simulation_histories(results, out / "cases.png", per_page=16)] == ["cases.png"]
    assert not (out / "cases_2.png").exists()
    # Six loadings: one panel each (before, past five the plot was skipped without a word).
    assert amplitude_branches(results, out / "branches.png") is not None


def test_a_long_sweep_draws_every_loadings_branches_in_one_coloured_panel(tmp_path):
    """13 loadings (past MAX_PANELS): one panel, coloured by the loading, never 13 tiny ones or
    none (before, past five loadings the plot was skipped)."""
    from combistab.reports._batch_results import load_batch
    from combistab.reports._plots import MAX_PANELS, PLOT_DPI, amplitude_branches
    from matplotlib.image import imread

    path = tmp_path / "long.toml"
    path.write_text(
        textwrap.dedent(
            f"""
            vehicle = "{bundled_vehicle()}"
            [vary]
            key = "{KEY}"
            range = {{ start = -7.4, stop = -6.2, count = {MAX_PANELS + 1} }}
            label = "d1 [m]"
            offset = 7.7
            [predict]
            orders = [3]
            [outputs]
            recording = false
            report = false
            """
        )
    )
    out = tmp_path / "out"
    run_batch(load_scenario(path), out, jobs=1, progress=None)
    results = load_batch(out)
    image = imread(amplitude_branches(results, out / "branches.png"))
    # One 10 x 5.5 in figure (small multiples of 13 would be 5 rows of 3.2 in).
    assert image.shape[:2] == (round(5.5 * PLOT_DPI), round(10.0 * PLOT_DPI))


def test_the_amplitude_table_says_when_the_two_cycles_are_not_the_same():
    """Above V_c of a supercritical loading AUTO's first cycle may lie past its fold while the
    normal form's is the one born at the Hopf point: the verdict skips the comparison, and the
    table says so instead of a difference (before, it showed e.g. -69 %)."""
    from types import SimpleNamespace

    import numpy as np
    from combistab.reports._markdown import _amplitude_rows
    from combistab.scenarios import SweepLabel, Verdict

    loading = {KEY: -6.2}
    offsets = np.array([1.0, 2.0])
    predict = SimpleNamespace(
        study="predict",
        status="completed",
        loading=(KEY, -6.2),
        parameters={"loading": loading},
        document={"predictions": {"order3": {"critical_speed_mps": 30.0}}},
        arrays=lambda: {
            "comparison_offsets_mps": offsets,
            "order3_hopf_cycle_at_offsets_rad": np.array([[0.05], [0.07]]),
        },
    )
    cycles = SimpleNamespace(
        study="cycles",
        status="completed",
        loading=(KEY, -6.2),
        parameters={"loading": loading},
        document={
            "labelled_cycles": [
                {"speed_mps": 31.0, "amplitude_rad": {"trailer": 0.051}},
                {"speed_mps": 32.0, "amplitude_rad": {"trailer": 0.23}},
            ]
        },
    )
    sweep = SweepLabel(KEY, "d1 [m]", 7.7, values=(-6.2,))
    results = SimpleNamespace(
        sweep=sweep, of=lambda study: [r for r in (predict, cycles) if r.study == study]
    )
    verdicts = [
        Verdict(
            check="order-3 amplitude of phi_1 vs AUTO-07p",
            kind="amplitude",
            case="d1 = 1.50 m, V - V_c = +2 m/s",
            passed=None,
            note="skipped: not the same cycle (one is on the branch born at the Hopf point, ...)",
            loading=loading,
        )
    ]
    rows = _amplitude_rows(results, cycles, verdicts)
    assert rows[0][:5] == ["d1 = 1.50 m", "+1", "0.051000", "0.050000", "-1.96e-02"]
    assert rows[1][:5] == ["d1 = 1.50 m", "+2", "0.230000", "0.070000", "not the same cycle (a fold between)"]
