"""Scenario files and batches: validation, resume, failures kept, parallelism-independent results."""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from combistab.scenarios import InputFileError, bundled_vehicle
from combistab.scenarios._batch import run_batch
from combistab.scenarios._scenario import load_scenario

VEHICLE = bundled_vehicle()


def scenario_text(extra: str = "") -> str:
    return f"""
        name = "small"
        description = "two engines, two speeds, a loading pair"
        vehicle = "{VEHICLE}"

        [vary]
        key = "units[1].cm_x_m"
        values = [-6.596, -6.2]

        [predict]
        orders = [3]

        [simulate]
        engines = ["native", "truncated"]
        speeds_mps = [22.0, 26.0]
        disturbances = [{{ phi_1 = 0.01 }}, {{ phi_1 = 0.4 }}]
        duration_s = 20.0
        {extra}
        """


def test_every_problem_of_a_scenario_is_reported_at_once(write_toml):
    path = write_toml(
        """
        vehicle = "no_such_vehicle.toml"
        colour = "red"

        [simulate]
        engines = ["native", "bullet"]
        speeds_mps = [22.0, -1.0]
        disturbances = [{ psi = 0.1 }]

        [fig5]
        engines = ["native"]
        lambdas_mps = [2.0]

        [outputs]
        recording = "yes"
        """
    )
    with pytest.raises(InputFileError) as caught:
        load_scenario(path)
    lines = caught.value.lines()
    source = str(path)
    expected = [
        f'{source}: vehicle: "no_such_vehicle.toml": no such file',
        f'{source}: simulate.engines[1]: "bullet": unknown engine; valid: exudyn, mujoco, native, truncated',
        f"{source}: simulate.speeds_mps[1]: -1.0: must be > 0",
        f"{source}: simulate.disturbances[0].psi: 0.1: unknown state; valid: phi_i, dphi_i (i >= 1), v, r",
        f"{source}: fig5.lambdas_mps[0]: 2.0: must be < 0 (the stable side of V_c)",
        f'{source}: outputs.recording: "yes": must be a boolean (true or false), not a string',
        f'{source}: colour: "red": unknown key; valid keys:',
    ]
    for start in expected:
        assert any(line.startswith(start) for line in lines), (start, lines)
    assert len(lines) == len(expected)


def test_cli_rejects_a_bad_scenario_and_runs_nothing(write_toml, tmp_path):
    path = write_toml(scenario_text(extra="budget = 3"))
    out = tmp_path / "out"
    run = subprocess.run(
        [sys.executable, "-m", "combistab.scenarios", "run", str(path), "--out", str(out)],
        capture_output=True,
        text=True,
    )
    assert run.returncode == 2
    assert "simulate.budget: 3: unknown key; valid keys: budget_s, disturbances" in run.stderr
    assert not out.exists()


def test_a_bad_loading_value_is_caught_before_anything_runs(write_toml):
    path = write_toml(
        f"""
        vehicle = "{VEHICLE}"
        [vary]
        key = "units[1].mass_kg"
        values = [25400.0, -5.0]
        [predict]
        """
    )
    with pytest.raises(
        InputFileError, match=r"vary \(units\[1\]\.mass_kg = -5\): .*units\[1\]\.mass_kg: -5\.0"
    ):
        load_scenario(path)


def _comparable(out_dir: Path) -> dict:
    """Every stored run's status, document and arrays, without wall-clock figures."""
    runs = {}
    for path in sorted((out_dir / "runs").glob("*.json")):
        record = json.loads(path.read_text())
        document = record["document"]
        document.pop("wall_seconds", None)
        npz = path.with_suffix(".npz")
        arrays = dict(np.load(npz)) if npz.exists() else {}
        runs[record["run_id"]] = (record["status"], json.dumps(document, sort_keys=True), arrays)
    return runs


@pytest.fixture(scope="module")
def serial_batch(tmp_path_factory):
    folder = tmp_path_factory.mktemp("serial")
    path = folder / "small.toml"
    path.write_text(textwrap.dedent(scenario_text()))
    summary = run_batch(load_scenario(path), folder / "out", jobs=1, progress=None)
    return path, folder / "out", summary


def test_batch_records_diverged_runs_as_results(serial_batch):
    _, out, summary = serial_batch
    # 2 loadings x (1 predict + 2 engines x 2 speeds x 2 disturbances)
    assert summary.total == 18 and summary.skipped == 0
    index = json.loads((out / "batch.json").read_text())
    statuses = {r["run_id"]: r["status"] for r in index["runs"]}
    # 0.4 rad is far beyond the unstable cycle (0.16 rad at 22 m/s), where the cubic truncation
    # blows up in finite time: the truncated runs diverge, and are kept as results.
    for loading in ("-6.596", "-6.2"):
        for speed in ("22", "26"):
            assert statuses[f"simulate__units[1].cm_x_m={loading}__truncated__V={speed}__d1"] == "diverged"
            assert statuses[f"simulate__units[1].cm_x_m={loading}__native__V={speed}__d0"] == "completed"
    assert summary.failed == 0


def test_results_do_not_depend_on_the_parallelism(serial_batch, tmp_path):
    path, serial_out, _ = serial_batch
    parallel_out = tmp_path / "parallel"
    run_batch(load_scenario(path), parallel_out, jobs=2, progress=None)
    serial, parallel = _comparable(serial_out), _comparable(parallel_out)
    assert serial.keys() == parallel.keys()
    for run_id in serial:
        assert serial[run_id][:2] == parallel[run_id][:2], run_id
        for name, array in serial[run_id][2].items():
            np.testing.assert_array_equal(array, parallel[run_id][2][name], err_msg=f"{run_id}: {name}")


def test_rerun_skips_what_is_done_and_retries_what_failed(write_toml, tmp_path, monkeypatch):
    from combistab.scenarios import _run_execution

    path = write_toml(scenario_text().replace("values = [-6.596, -6.2]", "values = [-6.596]"))
    scenario = load_scenario(path)
    out = tmp_path / "out"
    simulate = _run_execution.EXECUTORS["simulate"]

    def flaky(spec, vehicle):  # the 0.4 rad runs fail, as a crashing engine would
        if spec["parameters"]["disturbance"] == {"phi_1": 0.4}:
            raise RuntimeError("engine crashed")
        return simulate(spec, vehicle)

    monkeypatch.setitem(_run_execution.EXECUTORS, "simulate", flaky)
    first = run_batch(scenario, out, jobs=1, progress=None)
    # 1 predict + 2 engines x 2 speeds x 2 disturbances, of which the 0.4 rad half fails; the
    # others finish.
    assert first.statuses == {"completed": 5, "failed": 4}
    failed = json.loads(
        (out / "runs" / "simulate__units[1].cm_x_m=-6.596__native__V=22__d1.json").read_text()
    )
    assert failed["status"] == "failed" and failed["document"]["error"] == "RuntimeError: engine crashed"
    done = out / "runs" / "simulate__units[1].cm_x_m=-6.596__native__V=22__d0.json"
    stamp = done.stat().st_mtime_ns
    monkeypatch.setitem(_run_execution.EXECUTORS, "simulate", simulate)
    second = run_batch(scenario, out, jobs=1, progress=None)
    # Done runs are skipped (not rewritten); the failed ones are retried, and now run.
    assert second.skipped == 5 and done.stat().st_mtime_ns == stamp
    # The 0.4 rad runs, now run: the truncated engine blows up at both speeds (as in
    # test_batch_records_diverged_runs_as_results), native completes both.
    assert second.statuses == {"completed": 7, "diverged": 2}
    done.unlink()
    third = run_batch(scenario, out, jobs=1, progress=None)
    assert third.skipped == 8 and done.exists()


def test_disturbances_must_name_states_of_the_vehicle_and_values_are_unique(write_toml):
    text = (
        scenario_text().replace("{ phi_1 = 0.4 }", "{ phi_2 = 0.4 }").replace("[22.0, 26.0]", "[22.0, 22.0]")
    )
    with pytest.raises(InputFileError) as caught:
        load_scenario(write_toml(text))
    lines = caught.value.lines()
    assert any(
        line.endswith(
            "simulate.disturbances[1].phi_2: 0.4: tractor-semitrailer has articulation angles phi_1 only"
        )
        for line in lines
    ), lines
    assert any(
        line.endswith("simulate.speeds_mps[1]: 22.0: repeats simulate.speeds_mps[0]; each value once")
        for line in lines
    )


def test_dask_cluster_gives_the_same_results(serial_batch, tmp_path):
    distributed = pytest.importorskip("distributed")
    path, serial_out, _ = serial_batch
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=None
    ) as cluster:
        out = tmp_path / "dask"
        summary = run_batch(load_scenario(path), out, scheduler=cluster.scheduler_address, progress=None)
    assert summary.total == 18 and summary.failed == 0
    serial, remote = _comparable(serial_out), _comparable(out)
    assert serial.keys() == remote.keys()
    for run_id in serial:
        assert serial[run_id][:2] == remote[run_id][:2], run_id
        for name, array in serial[run_id][2].items():
            np.testing.assert_array_equal(array, remote[run_id][2][name], err_msg=f"{run_id}: {name}")


def test_report_and_recording_from_stored_runs(serial_batch):
    import rerun as rr
    from combistab.reports import build_report

    _, out, _ = serial_batch
    written = {p.name for p in build_report(out)}
    assert {
        "report.md",
        "small.rrd",
        "stability_boundary.png",
        "simulations.png",
        "eigenvalues.png",
    } <= written
    report = (out / "report.md").read_text()
    from combistab.derive import predict
    from combistab.scenarios import load_vehicle

    critical = predict(load_vehicle(VEHICLE), order=3).critical.speed_mps  # -6.596 is the file's own
    assert f"| units[1].cm_x_m = -6.596 | 3 | {critical:.6f} |" in report
    from combistab.reports._batch_recording import batch_blueprint
    from combistab.reports._batch_results import load_batch

    entities = {chunk.entity_path for chunk in rr.chunk.RrdReader(str(out / "small.rrd")).stream()}
    _, origins = batch_blueprint(load_batch(out))
    # Every view of the layout the viewer opens shows something that was logged.
    for origin in origins:
        assert any(e == origin or e.startswith(origin + "/") for e in entities), (origin, sorted(entities))
    phi = {}
    for chunk in rr.chunk.RrdReader(str(out / "small.rrd")).stream():
        batch = chunk.to_record_batch()
        # (Static chunks on the same entity carry the series' name and colour, no values.)
        if (
            chunk.entity_path.startswith("/articulation/")
            and chunk.entity_path.endswith("/phi_1")
            and "Scalars:scalars" in batch.schema.names
        ):
            phi.setdefault(chunk.entity_path, []).extend(
                v[0] for v in batch.column("Scalars:scalars").to_pylist()
            )
    # One series per simulate run (2 loadings x 2 engines x 2 speeds x 2 disturbances).
    assert len(phi) == 16
    stored = np.load(out / "runs" / "simulate__units[1].cm_x_m=-6.2__truncated__V=26__d0.npz")
    from combistab.reports._recording_cases import entity_path

    # In words: the loading (no label here: its key), the speed, the disturbance, the engine.
    entity = entity_path(
        "articulation", "units_1_.cm_x_m=-6.20", "V=26 m/s", "phi_1=0.01", "truncated", "phi_1"
    )
    assert entity in phi, sorted(phi)
    np.testing.assert_array_equal(phi[entity], stored["x"][:, 0])


def test_check_passes_on_the_default_vehicle_and_fails_a_wrong_tolerance(tmp_path):
    from combistab.scenarios import load_vehicle
    from combistab.scenarios._check import Check, check_lines, run_check

    vehicle = load_vehicle(VEHICLE)
    checks = run_check(vehicle, engines=("native", "truncated"), with_auto=False)
    assert [c.name for c in checks] == ["onset native", "onset truncated"]
    assert all(c.passed for c in checks)
    # A failing comparison is reported as such, with the verdict line naming it.
    lines = check_lines(vehicle, [*checks, Check("onset made-up", 25.0, checks[0].reference, 1e-3, False)])
    assert lines[-1] == "FAILED: onset made-up"
    # An engine that fails is a failed check, with its error, and the others are still run.
    failing = run_check(vehicle, engines=("bullet",), with_auto=False)
    assert failing[0].passed is False and failing[0].note.startswith("ValueError: Invalid engine 'bullet'")
    # On the command line an unknown engine is invalid input: exit 2 before anything runs.
    run = subprocess.run(
        [
            sys.executable,
            "-m",
            "combistab.scenarios",
            "check",
            "quick",
            "--engines",
            "native,bullet",
            "--no-auto",
        ],
        capture_output=True,
        text=True,
    )
    assert run.returncode == 2 and run.stdout == ""
    assert (
        "--engines: unknown engine 'bullet'; valid: exudyn, mujoco, native, truncated, truncated5"
        in run.stderr
    )


def test_every_bad_loading_and_generalized_hopf_rules_are_reported(write_toml):
    path = write_toml(
        f"""
        vehicle = "{VEHICLE}"
        [vary]
        key = "units[1].mass_kg"
        values = [-5.0, 25400.0, -7.0]
        [generalized_hopf]
        start = 30000.0
        """
    )
    with pytest.raises(InputFileError) as caught:
        load_scenario(path)
    lines = caught.value.lines()
    assert sum("vary (units[1].mass_kg = -5)" in line for line in lines) >= 1
    assert sum("vary (units[1].mass_kg = -7)" in line for line in lines) >= 1
    assert any(
        "generalized_hopf.start: 30000: must lie in the [vary] range -7 to 25400" in line for line in lines
    )
    no_vary = write_toml(f'vehicle = "{VEHICLE}"\n[generalized_hopf]\n', name="no_vary.toml")
    with pytest.raises(InputFileError, match=r"generalized_hopf: \(table\): needs a \[vary\] table"):
        load_scenario(no_vary)


def test_a_code_change_reruns_the_batch(serial_batch, tmp_path, monkeypatch):
    from combistab.scenarios import _scenario

    path, _, _ = serial_batch
    out = tmp_path / "out"
    assert run_batch(load_scenario(path), out, jobs=1, progress=None).skipped == 0
    assert run_batch(load_scenario(path), out, jobs=1, progress=None).skipped == 18
    monkeypatch.setattr(_scenario, "code_digest", lambda: "another version")
    # Results of another code version are not reused: every run is done again.
    assert run_batch(load_scenario(path), out, jobs=1, progress=None).skipped == 0


def test_a_speed_without_an_oscillatory_mode_keeps_its_run_and_reports_say_stable(write_toml, tmp_path):
    from combistab.reports import build_report

    path = write_toml(
        f"""
        vehicle = "{VEHICLE}"
        [predict]
        orders = [3]
        speed_range_mps = [1.0, 10.0]
        [simulate]
        engines = ["native"]
        speeds_mps = [5.0]
        duration_s = 10.0
        """
    )
    out = tmp_path / "out"
    summary = run_batch(load_scenario(path), out, jobs=1, progress=None)
    # At 5 m/s every eigenvalue is real (no envelope to predict), and the run is still a result.
    assert summary.statuses == {"completed": 2}
    assert "predicted_envelope" not in np.load(out / "runs" / "simulate__native__V=5__d0.npz").files
    build_report(out, recording=False)
    assert "| - | 3 | stable in 1 to 10 m/s |" in (out / "report.md").read_text()


@pytest.mark.slow
def test_generalized_hopf_study_matches_auto(write_toml, tmp_path):
    from combistab.engines._auto import AutoNotInstalledError, find_auto

    try:
        find_auto()
    except AutoNotInstalledError as error:
        pytest.skip(str(error))
    path = write_toml(
        f"""
        vehicle = "{bundled_vehicle("a_double")}"
        [vary]
        key = "units[3].cm_x_m"
        values = [-6.2, -5.6]
        [generalized_hopf]
        start = -5.9
        """
    )
    out = tmp_path / "out"
    assert run_batch(load_scenario(path), out, jobs=1, progress=None).statuses == {"completed": 1}
    document = json.loads((out / "runs" / "generalized_hopf.json").read_text())["document"]
    (predicted,) = document["predicted"]
    auto = document["auto"]["generalized_hopf"]
    # Two computations of the same zero of K3 (the normal form's Brent root to 1e-10; AUTO's GH
    # label on the continued Hopf curve, p(d) interpolated to 1e-15, 11 digits in its files).
    # Measured 3.1e-6 m apart (5e-7 relative); the bound is the 1e-6 relative asked of
    # AUTO's Hopf speed, applied to d and V (d = -5.86 m: 6e-6 m; V = 25.8 m/s: 2.6e-5 m/s).
    assert abs(auto["loading"] - predicted["loading"]) < 1e-6 * abs(predicted["loading"])
    assert abs(auto["speed_mps"] - predicted["speed_mps"]) < 1e-6 * predicted["speed_mps"]


def test_run_batch_writes_the_verdicts_as_the_cli_does(serial_batch):
    """The Python API gives the same verdicts.json as `combistab run` (before, only the CLI's
    report step wrote it)."""
    from combistab.scenarios import folder_verdicts

    _, out, _ = serial_batch
    document = json.loads((out / "verdicts.json").read_text())
    assert document["scenario"] == "small"
    assert document["verdicts"] == [v.document() for v in folder_verdicts(out)]
    # native vs truncated at 2 loadings x 2 speeds x 2 disturbances: one agreement verdict each.
    assert sum(r["kind"] == "engine_agreement" for r in document["verdicts"]) == 8
