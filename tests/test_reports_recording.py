"""Recordings: what the .rrd of a run and of a batch holds (read back with rerun's own reader),
the CSV, the poses, the vehicle drawn to scale and the batch layout."""

from __future__ import annotations

import csv

import numpy as np
import pytest
from combistab.engines import RunResult, Status, make_engine
from combistab.reports import write_run_recording
from combistab.reports._run_recording import unit_poses
from combistab.reports._vehicle_drawing import has_drawbar, unit_outline
from combistab.scenarios import bundled_vehicle, load_vehicle


@pytest.fixture(scope="module")
def vehicle():
    return load_vehicle(bundled_vehicle())


def path_part(text: str) -> str:
    import rerun as rr

    return rr.escape_entity_path_part(text)


def scalar_rows(rrd) -> dict[str, list[float]]:
    """Entity path -> every scalar logged there, in order."""
    import rerun as rr

    rows = {}
    for chunk in rr.chunk.RrdReader(str(rrd)).stream():
        batch = chunk.to_record_batch()
        if "Scalars:scalars" in batch.schema.names:
            values = [v[0] for v in batch.column("Scalars:scalars").to_pylist()]
            rows.setdefault(chunk.entity_path, []).extend(values)
    return rows


def entity_paths(rrd) -> set[str]:
    import rerun as rr

    return {chunk.entity_path for chunk in rr.chunk.RrdReader(str(rrd)).stream()}


def test_recording_holds_every_signal_and_the_csv_the_same_numbers(vehicle, tmp_path):
    engine = make_engine("native", vehicle)
    result = engine.run(22.0, [0.05, 0.0, 0.0, 0.0], 5.0)
    rrd, table = write_run_recording(vehicle, result, tmp_path / "out" / "run.rrd", engine.vehicle_tyres())
    rows = scalar_rows(rrd)
    wheels = engine.vehicle_tyres()
    # Tyre signals are grouped per unit (one view each, so that every legend stays short).
    expected = (
        {"/signals/articulation/phi_1", "/signals/states/v", "/signals/states/r", "/signals/states/dphi_1"}
        | {f"/signals/tyre_force/{path_part(w.split('.')[0])}/{path_part(w)}" for w in wheels}
        | {f"/signals/slip_angle/{path_part(w.split('.')[0])}/{path_part(w)}" for w in wheels}
        | {"/signals/drive_force"}
    )
    assert set(rows) == expected
    # The top view: every unit's body, hitches, mass centre, wheels and tyre-force arrows.
    paths = entity_paths(rrd)
    for unit in vehicle.units:
        for part in ("body", "hitches", "mass_centre", "wheels", "tyre_forces"):
            assert f"/top_view/{unit.name}/{part}" in paths
    assert np.array_equal(rows["/signals/articulation/phi_1"], result.state("phi_1"))
    assert np.array_equal(rows["/signals/drive_force"], result.drive_force)
    with open(table) as handle:
        records = list(csv.DictReader(handle))
    assert len(records) == len(result.t)
    # Every column names its unit (issue 14): time, the states, then per wheel force and slip.
    assert list(records[0]) == (
        ["t_s", "phi_1_rad", "v_mps", "r_radps", "dphi_1_radps"]
        + [f"tyre_force_{w}_N" for w in wheels]
        + [f"slip_angle_{w}_rad" for w in wheels]
        + ["drive_force_N"]
    )
    # CSV keeps Python's shortest round-trip repr of each float: exact.
    assert [float(r["phi_1_rad"]) for r in records] == result.state("phi_1").tolist()
    assert [float(r["dphi_1_radps"]) for r in records] == result.state("dphi_1").tolist()
    assert [float(r[f"tyre_force_{wheels[0]}_N"]) for r in records] == result.tyre_force[:, 0].tolist()


def test_poses_of_a_steady_turn_follow_the_circle(vehicle):
    # Truth: with r = omega and v = 0 the mass centre moves on a circle of radius V / omega:
    # x + V t = (V / omega) sin(omega t), y = (V / omega)(1 - cos(omega t)); the trailer's
    # origin is its hitch, at rear_hitch_x_m along the tractor's heading.
    speed, omega = 20.0, 0.1
    t = np.linspace(0.0, 10.0, 10001)
    x = np.column_stack([np.full_like(t, 0.02), np.zeros_like(t), np.full_like(t, omega), np.zeros_like(t)])
    result = RunResult(
        "test",
        speed,
        ("phi_1", "v", "r", "dphi_1"),
        t,
        x,
        np.zeros((len(t), 0)),
        np.zeros((len(t), 0)),
        np.zeros(0),
        Status.COMPLETED,
        "",
    )
    (x0, y0, h0), (x1, y1, h1) = unit_poses(vehicle, result)
    radius = speed / omega
    # Trapezoidal integration with dt = 1e-3 s: error ~ dt^2 / 12 * |x''| * T ~ 1e-7 m * 10.
    assert np.max(np.abs(x0 - (radius * np.sin(omega * t) - speed * t))) < 1e-5
    assert np.max(np.abs(y0 - radius * (1 - np.cos(omega * t)))) < 1e-5
    assert np.allclose(h1, h0 + 0.02, atol=1e-15)
    hitch = vehicle.units[0].rear_hitch_x_m
    assert np.allclose(x1, x0 + hitch * np.cos(h0), atol=1e-12)
    assert np.allclose(y1, y0 + hitch * np.sin(h0), atol=1e-12)


@pytest.mark.parametrize("name", ["tractor_semitrailer", "a_double", "a_triple"])
def test_each_unit_is_drawn_ending_at_its_hitches(name):
    # Issue 14: every box reached 1 m past its hitches, so car and caravan (truck and dolly)
    # overlapped by 2 m. A coupled unit's body never reaches ahead of its front hitch (its
    # origin); a rear hitch behind the axles is where the body ends; a dolly hangs on a drawbar.
    vehicle = load_vehicle(bundled_vehicle(name))
    for unit in vehicle.units:
        low, high = unit_outline(unit)
        if unit.front_hitch_carries_load is not None:
            assert high <= 0.0
        if unit.rear_hitch_x_m is not None and unit.rear_hitch_x_m < min(a.x_m for a in unit.axles):
            assert low == unit.rear_hitch_x_m
        assert low <= min(a.x_m for a in unit.axles) and max(a.x_m for a in unit.axles) <= high
    for ahead, behind in zip(vehicle.units, vehicle.units[1:], strict=False):
        # Behind a rear hitch that is behind the unit's wheels (not over a fifth wheel), the next
        # unit's body starts at or behind the hitch: the two never overlap.
        if ahead.rear_hitch_x_m < min(a.x_m for a in ahead.axles):
            assert unit_outline(behind)[1] <= 0.0 and unit_outline(ahead)[0] == ahead.rear_hitch_x_m
    if name == "a_double":
        dolly = next(u for u in vehicle.units if u.name == "dolly")
        assert has_drawbar(dolly) and unit_outline(dolly)[1] < 0.0


# -- the batch recording: a synthetic two-loading, two-engine batch --------------------------------

SWEEP = {"key": "units[1].cm_x_m", "label": "d1 [m]", "offset": 7.7, "values": [-7.2, -6.7]}
"""Two loadings of the bundled tractor-semitrailer: d1 = 0.50 m and 1.00 m."""

GROWTH_PER_S = 0.05
"""Growth rate of the synthetic signals [1/s]: phi_1 reaches 0.01 e^0.5 = 0.016 rad in 10 s."""


def _write_run(runs, run_id, study, parameters, document, arrays=None):
    import json

    record = {"run_id": run_id, "study": study, "status": "completed", "parameters": parameters}
    (runs / f"{run_id}.json").write_text(json.dumps(record | {"document": document}))
    if arrays is not None:
        np.savez(runs / f"{run_id}.npz", **arrays)


@pytest.fixture(scope="module")
def synthetic_batch(tmp_path_factory):
    """A batch folder: per loading one prediction and native + mujoco runs at 24 m/s whose linear
    envelope grows 10x faster than the simulated signal (as past V_c, where it reached 600 rad)."""
    import json

    out = tmp_path_factory.mktemp("batch")
    runs = out / "runs"
    runs.mkdir()
    ids = []
    t = np.linspace(0.0, 10.0, 1001)
    tyres = [
        f"{u}.axle{k}.{s}" for u, n in (("tractor", 2), ("semitrailer", 1)) for k in range(n) for s in "LR"
    ]
    for value in SWEEP["values"]:
        loading = {SWEEP["key"]: value}
        predict_id = f"predict__{SWEEP['key']}={value:g}"
        speeds = np.linspace(10.0, 40.0, 31)
        eigenvalues = np.stack([0.03 * (speeds - 24.0) + 1.7j, 0.03 * (speeds - 24.0) - 1.7j], axis=1)
        _write_run(
            runs,
            predict_id,
            "predict",
            {"loading": loading, "orders": [3]},
            {"predictions": {"order3": {"critical_speed_mps": 24.0, "frequency_rad_s": 1.7}}},
            {"eigenvalue_speed_mps": speeds, "eigenvalues": eigenvalues},
        )
        ids.append(predict_id)
        for engine, offset in (("native", 0.0), ("mujoco", 1e-4)):
            run_id = f"simulate__{SWEEP['key']}={value:g}__{engine}__V=24__d0"
            phi = 0.01 * np.exp(GROWTH_PER_S * t) * np.sin(1.7 * t) + offset * t / 10.0
            x = np.column_stack([phi, 0.1 * phi, 0.05 * phi, 1.7 * phi])
            arrays = {
                "t": t,
                "x": x,
                "slip_angle": np.tile(0.01 * phi[:, None], (1, 6)),
                "tyre_force": np.tile(1e4 * phi[:, None], (1, 6)),
                "drive_force": np.zeros_like(t),
                "predicted_envelope": 0.01 * np.exp(10 * GROWTH_PER_S * t),
            }
            parameters = {
                "loading": loading,
                "engine": engine,
                "speed_mps": 24.0,
                "disturbance": {"phi_1": 0.01},
            }
            document = {
                "engine": engine,
                "states": ["phi_1", "v", "r", "dphi_1"],
                "tyres": tyres,
                "message": "",
            }
            _write_run(runs, run_id, "simulate", parameters, document, arrays)
            ids.append(run_id)
    (out / "batch.json").write_text(
        json.dumps(
            {
                "scenario": "synthetic",
                "vary": SWEEP,
                "runs": [{"run_id": i, "study": i.split("__")[0], "status": "completed"} for i in ids],
            }
        )
    )
    (out / "scenario.toml").write_text("# synthetic\n")
    (out / "vehicle.toml").write_text(bundled_vehicle().read_text())
    return out


@pytest.fixture(scope="module")
def batch_rrd(synthetic_batch):
    from combistab.reports._batch_recording import write_batch_recording
    from combistab.reports._batch_results import load_batch

    return write_batch_recording(load_batch(synthetic_batch), synthetic_batch / "synthetic.rrd")


CASES = [f"{path_part(f'd1={d} m')}/{path_part('V=24 m/s')}" for d in ("0.50", "1.00")]
"""The two cases' entity-path parts, in words."""


def test_batch_entity_paths_name_loadings_and_speeds_in_words(batch_rrd):
    paths = entity_paths(batch_rrd)
    # Issue 14: `units_1_pcm_x_mm7p2_V24_d0/linear_envelope_minus`; now d1=0.50 m/V=24 m/s/native.
    assert not [p for p in paths if "cm_x" in p or "units" in p or "_d0" in p]
    for case in CASES:
        for engine in ("native", "mujoco"):
            assert f"/articulation/{case}/{engine}/phi_1" in paths
            # Every run has its own top view (not only the batch's first run).
            assert f"/vehicle/{case}/{engine}/semitrailer/body" in paths
        assert f"/difference/{case}/{path_part('mujoco - native')}/phi_1" in paths


def test_batch_envelope_is_clipped_to_the_simulated_range_and_differences_are_exact(batch_rrd):
    from combistab.reports._recording_cases import ENVELOPE_MARGIN

    rows = scalar_rows(batch_rrd)
    for case in CASES:
        simulated = max(np.max(np.abs(rows[f"/articulation/{case}/{e}/phi_1"])) for e in ("native", "mujoco"))
        envelope = rows[f"/articulation/{case}/{path_part('linear envelope')}/plus"]
        # Unclipped it reaches 0.01 e^5 = 1.48 rad, 90x the signal; clipped it runs up to the
        # margin and stops at the sample before it would pass it (cut, not dropped).
        limit = ENVELOPE_MARGIN * simulated
        assert np.max(np.abs(envelope)) <= limit
        t = np.linspace(0.0, 10.0, 1001)
        assert len(envelope) == np.argmax(0.01 * np.exp(10 * GROWTH_PER_S * t) > limit) > 100
        difference = rows[f"/difference/{case}/{path_part('mujoco - native')}/phi_1"]
        # Same samples on both sides, so the difference is the 1e-4 t / 10 s ramp to rounding.
        assert np.allclose(difference, 1e-4 * np.linspace(0.0, 1.0, 1001), rtol=0, atol=1e-15)


def test_batch_blueprint_groups_views_per_loading(synthetic_batch):
    from combistab.reports._batch_blueprint import batch_blueprint, views
    from combistab.reports._batch_results import load_batch

    blueprint, origins = batch_blueprint(load_batch(synthetic_batch))
    tabs = blueprint.root_container.contents
    names = [tab.name for tab in tabs]
    # Overview first, then one tab per loading, named in words.
    assert names[:3] == ["overview", "d1 = 0.50 m", "d1 = 1.00 m"]
    for tab, case in zip(tabs[1:3], CASES, strict=True):
        assert {v.origin for v in views(tab)} == {
            f"/articulation/{case}",
            f"/difference/{case}",
            f"/vehicle/{case}",
        }
    overview = list(views(tabs[0]))
    assert overview[0].origin == "/bifurcation" and "/verdicts" in origins
    # A sweep's overview overlays every loading of one speed in one view (the native runs again,
    # named by loading), beside every engine's difference at that speed.
    speed = f"/{path_part('by loading')}/{path_part('V=24 m/s')}"
    assert [v.origin for v in overview[2:]] == [speed, "/difference"]
    assert sorted(overview[3].contents) == sorted(f"/difference/{case}/**" for case in CASES)


def test_batch_sweep_overview_names_each_loading(batch_rrd):
    import rerun as rr

    speed = f"/{path_part('by loading')}/{path_part('V=24 m/s')}"
    rows = scalar_rows(batch_rrd)
    names = {}
    for chunk in rr.chunk.RrdReader(str(batch_rrd)).stream():
        batch = chunk.to_record_batch()
        if chunk.entity_path.startswith(speed) and "SeriesLines:names" in batch.schema.names:
            names[chunk.entity_path] = batch.column("SeriesLines:names").to_pylist()[0][0]
    # The legend says the loading in words, and the numbers are the native run's.
    assert names == {f"{speed}/{path_part(f'd1={d} m')}/phi_1": f"d1 = {d} m" for d in ("0.50", "1.00")}
    for d, case in zip(("0.50", "1.00"), CASES, strict=True):
        assert rows[f"{speed}/{path_part(f'd1={d} m')}/phi_1"] == rows[f"/articulation/{case}/native/phi_1"]


@pytest.mark.parametrize(
    ("parameters", "segment"),
    [
        ({"speed_mps": 24.0}, "V=24 m/s"),
        ({"speed_relative_to_critical_mps": -2.0}, "V=V_c-2 m/s"),
        ({"speed_relative_to_critical_mps": 0.0}, "V=V_c"),
        ({"speed_relative_to_critical_mps": 0.5}, "V=V_c+0.5 m/s"),
    ],
)
def test_a_case_is_named_by_its_speed_or_its_offset_from_v_c(parameters, segment):
    # A run at V_c + offset has no fixed speed in its parameters (its V_c is found when it runs),
    # so its loadings share one speed group: "V=V_c-2 m/s" in every loading's tab.
    from types import SimpleNamespace

    from combistab.reports._recording_cases import speed_segment

    assert speed_segment(SimpleNamespace(parameters=parameters)) == segment


def test_run_layout_has_one_tyre_force_view_per_unit():
    # Issue 14: one tyre-force view with every wheel's legend covered its curves; one view per
    # unit, its colours named in the title.
    from combistab.reports._batch_blueprint import views
    from combistab.reports._run_recording import _blueprint

    vehicle = load_vehicle(bundled_vehicle("a_double"))
    engine = make_engine("native", vehicle)
    result = engine.run(22.0, [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.05, 0.0], 2.0)
    origins = [v.origin for v in views(_blueprint(vehicle, result).root_container)]
    assert [o for o in origins if o.startswith("/signals/tyre_force/")] == [
        f"/signals/tyre_force/{unit.name}" for unit in vehicle.units
    ]
    assert {"/top_view", "/run", "/signals/articulation", "/signals/drive_force"} <= set(origins)
