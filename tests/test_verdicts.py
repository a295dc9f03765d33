"""Verdicts (issue 14): every batch's cross-checks in verdicts.json, at the top of report.md, and
through `combistab check DIR [--junit FILE]` (exit 3 only when a gated verdict fails)."""

from __future__ import annotations

import json
import re
import shutil
import textwrap
import xml.etree.ElementTree as ET

import numpy as np
import pytest
from combistab.scenarios import bundled_vehicle
from combistab.scenarios._batch_verdicts import folder_verdicts
from combistab.scenarios._cli import main
from combistab.scenarios._json_output import json_text
from combistab.scenarios._run_store import _checksum
from combistab.scenarios._verdicts import ONSET_RELATIVE_TOLERANCE, THEORY_RELATIVE_TOLERANCE, Verdict

RECORD_FIELDS = {
    "check",
    "case",
    "measured",
    "reference",
    "difference",
    "tolerance",
    "tolerance_why",
    "pass",
    "note",
}
"""What the issue asks of every verdict record (plus kind, unit, gate, loading, engine)."""


@pytest.fixture(scope="module")
def small_batch(tmp_path_factory):
    """A real batch, small enough for the fast tests (about 5 s): the predictions, native's onset,
    and native vs truncated at 22 and 26 m/s from a small and a large start (0.4 rad, where the
    truncated equations leave the full ones: a finding). No AUTO, no recording."""
    folder = tmp_path_factory.mktemp("verdicts")
    scenario = folder / "small.toml"
    scenario.write_text(
        textwrap.dedent(
            f"""
            name = "small"
            vehicle = "{bundled_vehicle()}"
            [predict]
            orders = [3]
            [onset]
            engines = ["native"]
            [simulate]
            engines = ["native", "truncated"]
            speeds_mps = [22.0, 26.0]
            disturbances = [{{ phi_1 = 0.01 }}, {{ phi_1 = 0.4 }}]
            duration_s = 20.0
            [outputs]
            recording = false
            """
        )
    )
    out = folder / "out"
    # A failed cross-check of the theory is a finding, not an error: the batch exits 0.
    assert main(["run", str(scenario), "--jobs", "1", "--out", str(out)]) == 0
    return out


def test_a_batch_writes_its_verdicts_and_the_report_opens_with_them(small_batch):
    document = json.loads((small_batch / "verdicts.json").read_text())
    records = document["verdicts"]
    assert all(RECORD_FIELDS <= set(r) for r in records)
    assert document["summary"]["total"] == len(records)
    # Native's onset against the V_c its run stored, with the gate's tolerance and its reason.
    (onset,) = [r for r in records if r["kind"] == "onset"]
    stored = json.loads((small_batch / "runs" / "onset__native.json").read_text())["document"]
    assert (onset["measured"], onset["reference"]) == (
        stored["onset_speed_mps"],
        stored["predicted_speed_mps"],
    )
    assert onset["difference"] == pytest.approx(stored["relative_difference"], rel=1e-12)  # the same quotient
    assert onset["tolerance"] == ONSET_RELATIVE_TOLERANCE and onset["gate"] and onset["pass"] is True
    assert "4x the worst measured bar" in onset["tolerance_why"]
    # One engine-agreement verdict per simulated case (truncated vs native), not gated.
    agreement = {r["case"]: r for r in records if r["kind"] == "engine_agreement"}
    assert set(agreement) == {f"V = {v} m/s, phi_1 = {a}, truncated" for v in (22, 26) for a in (0.01, 0.4)}
    assert not any(r["gate"] for r in agreement.values())
    assert all(r["tolerance"] == THEORY_RELATIVE_TOLERANCE for r in agreement.values())
    # From 0.01 rad at 22 m/s (stable) the truncated equations follow native closely (the run
    # decays, so the cubic terms never matter): a pass, whatever else happens.
    assert agreement["V = 22 m/s, phi_1 = 0.01, truncated"]["pass"] is True
    failed = [r for r in agreement.values() if r["pass"] is False]
    assert failed and all("beyond the truncated equations' range" in r["note"] for r in failed)
    # The records read back as the same verdicts the folder gives.
    assert [Verdict.from_document(r) for r in records] == folder_verdicts(small_batch)
    # report.md: the Verdicts section comes first, with the counts, the failed rows and the reasons.
    report = (small_batch / "report.md").read_text()
    assert report.index("## Verdicts") < report.index("## Predictions") < report.index("## Simulations")
    s = document["summary"]
    assert (
        f"**{s['total']} cross-checks: {s['passed']} pass, {s['failed']} fail, {s['skipped']} skipped.**"
        in report
    )
    assert "The gate (precision checks: `combistab check DIR`, exit 3 on a miss) passes." in report
    assert "[a] the whole error bar |onset - V_c| + uncertainty within 1e-5 of V_c" in report


def _testcases(path):
    root = ET.parse(path).getroot()
    (suite,) = root.findall("testsuite")
    return suite, suite.findall("testcase")


def test_check_dir_writes_junit_with_one_readable_case_per_verdict(small_batch, tmp_path, capsys):
    xml = tmp_path / "ci" / "verdicts.xml"
    # Findings only (the truncated runs at 0.4 rad): the gate passes, exit 0.
    assert main(["check", str(small_batch), "--junit", str(xml)]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[-2:] == ["gate passed", f"wrote {xml}"]
    records = json.loads((small_batch / "verdicts.json").read_text())["verdicts"]
    suite, cases = _testcases(xml)
    assert len(cases) == len(records) == int(suite.get("tests"))
    names = [c.get("name") for c in cases]
    assert names[0] == "onset speed (native) vs predicted V_c: native"
    assert "truncated vs native: simulated phi_1: V = 26 m/s, phi_1 = 0.4, truncated" in names
    # Readable: words, numbers with units; no raw keys or mangled entity names.
    assert all(re.fullmatch(r"[\w .,()=:+/-]+", n) and "_p" not in n for n in names), names
    failures = [f for c in cases for f in c.findall("failure")]
    assert len(failures) == int(suite.get("failures")) == sum(r["pass"] is False for r in records)
    assert {f.get("type") for f in failures} == {"finding"}
    assert all(c.get("classname").startswith("combistab.") for c in cases)


def test_check_on_a_vehicle_writes_the_gate_as_junit(tmp_path, capsys):
    xml = tmp_path / "gate.xml"
    args = ["check", str(bundled_vehicle()), "--engines", "native", "--no-auto", "--junit", str(xml)]
    assert main(args) == 0
    assert capsys.readouterr().out.splitlines()[-2:] == ["all checks passed", f"wrote {xml}"]
    suite, (case,) = _testcases(xml)
    assert case.get("name") == "onset speed (native) vs predicted V_c: tractor-semitrailer"
    assert case.get("classname") == "combistab.gate.onset" and suite.get("failures") == "0"
    assert "4x the worst measured bar" in case.find("system-out").text  # the tolerance's reason


def _doctor(out, run_id: str, change) -> None:
    """Edit a stored run's document and give the record a matching checksum (as if the run had
    produced it), so that the folder is intact and only its numbers differ."""
    path = out / "runs" / f"{run_id}.json"
    record = json.loads(path.read_text())
    change(record["document"])
    record["checksum"] = _checksum(record)
    path.write_text(json_text(record))


def test_a_failing_gated_verdict_makes_check_exit_3(small_batch, tmp_path, capsys):
    doctored = tmp_path / "doctored"
    shutil.copytree(small_batch, doctored)

    def onset_off_by_1e_4(document):  # 10x the gate's tolerance (1e-5 of V_c)
        document["onset_speed_mps"] = document["predicted_speed_mps"] * (1 + 1e-4)

    _doctor(doctored, "onset__native", onset_off_by_1e_4)
    xml = tmp_path / "verdicts.xml"
    assert main(["check", str(doctored), "--junit", str(xml)]) == 3
    out = capsys.readouterr().out.splitlines()
    assert out[-2] == "FAILED: onset speed (native) vs predicted V_c: native"
    _, cases = _testcases(xml)
    (gate,) = [f for c in cases for f in c.findall("failure") if f.get("type") == "gate"]
    assert gate.get("message").startswith("gate: +- ")
    # The batch's own report is not affected, and a record edited without its checksum is
    # damaged: invalid input (exit 2), never a verdict.
    path = doctored / "runs" / "onset__native.json"
    path.write_text(path.read_text().replace('"status": "completed"', '"status": "diverged"'))
    assert main(["check", str(doctored)]) == 2
    assert "does not match its checksum" in capsys.readouterr().err


@pytest.mark.slow
def test_quick_has_every_kind_of_verdict_and_its_gate_passes(tmp_path, capsys):
    """The quick scenario (about 60 s): every kind of cross-check, the precision checks pass, and
    next to V_c the normal form matches AUTO (it is asymptotically exact there)."""
    from combistab.engines._auto import AutoNotInstalledError, find_auto

    try:
        find_auto()
    except AutoNotInstalledError as error:
        pytest.skip(str(error))
    out = tmp_path / "quick"
    assert main(["run", "quick", "--out", str(out)]) == 0
    records = json.loads((out / "verdicts.json").read_text())["verdicts"]
    kinds = {r["kind"] for r in records}
    assert kinds == {"auto_hopf", "onset", "amplitude", "fold", "fig5_threshold", "engine_agreement"}
    assert all(r["pass"] is True for r in records if r["gate"]), [
        r for r in records if r["gate"] and not r["pass"]
    ]
    assert {r["engine"] for r in records if r["kind"] == "onset"} == {"native", "exudyn", "mujoco"}
    nearest = [r for r in records if r["kind"] == "amplitude" and r["case"] == "V - V_c = -0.25 m/s"]
    assert len(nearest) == 2 and all(r["pass"] for r in nearest)  # orders 3 and 5
    (fold,) = [r for r in records if r["kind"] == "fold"]
    assert fold["gate"] is False and "order 5 predicts a fold" in fold["note"]
    capsys.readouterr()
    xml = tmp_path / "quick.xml"
    assert main(["check", str(out), "--junit", str(xml)]) == 0
    assert len(_testcases(xml)[1]) == len(records)


def test_verdict_cases_name_the_loading_by_the_vary_label(tmp_path):
    """With [vary] label and offset, a case reads "d1 = 1.104 m" (cm_x_m + 7.7 m), not the raw key."""
    scenario = tmp_path / "vary.toml"
    scenario.write_text(
        textwrap.dedent(
            f"""
            vehicle = "{bundled_vehicle()}"
            [vary]
            key = "units[1].cm_x_m"
            values = [-6.596, -6.2]
            label = "d1 [m]"
            offset = 7.7
            [onset]
            engines = ["native"]
            [outputs]
            recording = false
            report = false
            """
        )
    )
    out = tmp_path / "out"
    assert main(["run", str(scenario), "--jobs", "1", "--out", str(out)]) == 0
    records = json.loads((out / "verdicts.json").read_text())["verdicts"]  # written without a report
    assert [r["case"] for r in records] == ["d1 = 1.104 m, native", "d1 = 1.50 m, native"]
    assert [r["loading"] for r in records] == [{"units[1].cm_x_m": -6.596}, {"units[1].cm_x_m": -6.2}]


def test_a_batch_with_continuation_only_skips_the_hopf_check_instead_of_failing_it():
    """No [predict], [onset] or [fig5] run: there is no V_c in the batch to compare AUTO with.

    Before the fix the Hopf point AUTO found was reported as "where none is predicted", a gated
    failure (check DIR exit 3) on a batch that had no prediction at all.
    """
    from combistab.scenarios._batch_verdicts import batch_verdicts

    cycles = {
        "run_id": "cycles",
        "study": "cycles",
        "status": "completed",
        "parameters": {"loading": {}},
        "document": {"speed_range_mps": [1.0, 60.0], "hopf_speeds_mps": [24.2061764]},
    }
    (verdict,) = [v for v in batch_verdicts([cycles], lambda run_id: {}) if v.kind == "auto_hopf"]
    assert verdict.passed is None
    assert "no prediction" in verdict.note


def test_a_hopf_point_where_a_prediction_says_stable_fails():
    """The same AUTO result beside a prediction of this loading that finds no V_c: a real miss."""
    from combistab.scenarios._batch_verdicts import batch_verdicts

    loading = {"loading": {}}
    cycles = {
        "run_id": "cycles",
        "study": "cycles",
        "status": "completed",
        "parameters": loading,
        "document": {"speed_range_mps": [1.0, 60.0], "hopf_speeds_mps": [24.2061764]},
    }
    predict = {
        "run_id": "predict",
        "study": "predict",
        "status": "completed",
        "parameters": loading,
        "document": {"predictions": {"order3": {"critical_speed_mps": None, "instability": None}}},
    }
    verdicts = batch_verdicts([cycles, predict], lambda run_id: {})
    (verdict,) = [v for v in verdicts if v.kind == "auto_hopf"]
    assert verdict.passed is False and "where none is predicted" in verdict.note


def test_engine_agreement_sees_a_disagreement_in_a_rear_articulation():
    """Two full engines that agree on phi_1 but not on phi_2: a gated failure.

    On a long chain the critical mode lives in the rear articulations; comparing phi_1 alone
    passed this case (before the fix).
    """
    from combistab.scenarios._batch_verdicts import batch_verdicts

    t = np.linspace(0.0, 60.0, 6001)
    phi_1, phi_2 = 0.001 * np.sin(2.0 * t), 0.1 * np.sin(2.0 * t + 0.3)
    states = ["phi_1", "phi_2", "v", "r", "dphi_1", "dphi_2"]

    def run(engine, rear_scale):
        x = np.zeros((len(t), len(states)))
        x[:, 0], x[:, 1] = phi_1, rear_scale * phi_2
        record = {
            "run_id": engine,
            "study": "simulate",
            "status": "completed",
            "parameters": {
                "engine": engine,
                "speed_mps": 24.0,
                "disturbance": {"phi_1": 0.001},
                "duration_s": 60.0,
                "loading": {},
            },
            "document": {"states": states},
        }
        return record, {"t": t, "x": x}

    runs = dict([("native", run("native", 1.0)), ("mujoco", run("mujoco", 1.01))])
    verdicts = batch_verdicts([r for r, _ in runs.values()], lambda run_id: runs[run_id][1])
    (verdict,) = [v for v in verdicts if v.kind == "engine_agreement"]
    # 1 % of the rear swing, far past MuJoCo's bound (its RK4 error at 2 rad/s: ~1e-6 over 60 s).
    assert verdict.gate and verdict.passed is False
    assert verdict.difference == pytest.approx(0.01, rel=1e-6)


def _simulated(engine: str, t, y, *, speed=24.0):
    """A stored simulate record of one articulation angle ``y`` (rad) and its arrays."""
    x = np.zeros((len(t), 3))
    x[:, 0] = y
    record = {
        "run_id": engine,
        "study": "simulate",
        "status": "completed",
        "parameters": {
            "engine": engine,
            "speed_mps": speed,
            "disturbance": {"phi_1": 0.01},
            "duration_s": float(t[-1]),
            "loading": {},
        },
        "document": {"states": ["phi_1", "v", "r"]},
    }
    return record, {"t": t, "x": x}


@pytest.mark.parametrize(
    ("engine", "drift", "passed"),
    [
        # A long chain's faster critical mode (2.7 rad/s): Exudyn's phase error (omega h)^2 / 12
        # per radian at h = 5 ms gives 2.5e-3 over 60 s; a 2.0e-3 drift (measured 2.1e-3 on the
        # A-triple) is inside it (a false FAIL against the old 1e-3 per minute).
        ("exudyn", 2.0e-3, True),
        # MuJoCo's RK4 at h = 10 ms: (omega h)^4 / 120 per radian, 7e-7 over 60 s, so a 1e-5 drift
        # is a real disagreement (it passed the old 1e-3 per minute).
        ("mujoco", 1.0e-5, False),
    ],
)
def test_engine_agreement_bound_follows_each_engines_error_model(engine, drift, passed):
    from combistab.scenarios import batch_verdicts

    t = np.linspace(0.0, 60.0, 6001)
    omega = 2.7
    reference = 0.1 * np.sin(omega * t)
    # A phase drift growing linearly: |y - y_ref| / 0.1 reaches ``drift`` at 60 s.
    shifted = 0.1 * np.sin(omega * t + drift * t / 60.0)
    runs = dict([("native", _simulated("native", t, reference)), (engine, _simulated(engine, t, shifted))])
    verdicts = batch_verdicts([r for r, _ in runs.values()], lambda run_id: runs[run_id][1])
    (verdict,) = [v for v in verdicts if v.kind == "engine_agreement"]
    # The largest |y - y_ref| is drift * |cos| at the sample nearest the end's crest: within 2 %.
    assert verdict.difference == pytest.approx(drift, rel=2e-2)
    assert verdict.passed is passed
    assert verdict.tolerance_why.startswith(f"{engine} vs native: ")


def test_engine_steps_of_the_error_models_are_the_engines_defaults():
    import inspect

    from combistab.engines._registry import engine_class
    from combistab.scenarios._verdicts import ENGINE_STEP_S

    for engine, step in ENGINE_STEP_S.items():
        default = inspect.signature(engine_class(engine)).parameters["step_s"].default
        assert default == step, engine


def test_fig5_tolerance_uses_the_largest_articulations_amplitude():
    """phi_1 swings 0.02 rad but the rear angle 0.1 rad: a^2 = 1e-2, not 4e-4 (a threshold 0.5 %
    off the shooting cycle passes; with phi_1's amplitude it failed)."""
    from combistab.scenarios import batch_verdicts

    shooting = 0.02
    threshold = shooting * (1 + 5e-3)
    fig5 = {
        "run_id": "fig5",
        "study": "fig5",
        "status": "completed",
        "parameters": {"engine": "native", "lambda_mps": -2.0, "loading": {}},
        "document": {
            "speed_mps": 22.0,
            "shooting_cycle_rad": shooting,
            "cycle_shape": {"u1": 1.0, "u2": -2.0, "u3": 5.0},
            "engines": [
                {
                    "engine": "native",
                    "threshold_rad": threshold,
                    "decays_rad": threshold - 1e-7,
                    "grows_rad": threshold + 1e-7,
                }
            ],
        },
    }
    (verdict,) = batch_verdicts([fig5], lambda run_id: {})
    assert verdict.tolerance == pytest.approx(1e-5 + 0.1**2, rel=1e-9)  # bracket width + a^2
    assert verdict.passed is True
    assert "largest articulation's amplitude 0.1 rad" in verdict.note


def test_fig5_runs_store_the_critical_modes_shape():
    """The shape the Fig. 5 verdict scales by: on the A-triple a rear angle swings more than phi_1."""
    from combistab.scenarios import load_vehicle
    from combistab.scenarios._run_execution import _cycle_shape

    vehicle = load_vehicle(bundled_vehicle("a_triple"))
    shape = _cycle_shape(vehicle, 24.0)
    assert list(shape) == [u.name for u in vehicle.units[1:]]
    assert shape[vehicle.units[1].name] == 1.0 and max(shape.values()) > 1.0


@pytest.mark.parametrize("module", ["_build", "_markdown", "_plots", "_batch_results"])
def test_the_report_reads_verdicts_through_the_public_api(module):
    """reports/ sits above scenarios/: what it needs (verdicts, labels, write_atomic) is exported
    by combistab.scenarios; before, _build and _markdown imported scenarios._verdicts and
    scenarios._batch_verdicts."""
    from pathlib import Path

    import combistab.reports

    source = (Path(combistab.reports.__file__).parent / f"{module}.py").read_text()
    assert not re.findall(r"combistab\.scenarios\._\w+", source)
