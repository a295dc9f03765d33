"""derive/'s generated full equations and the engines' accelerations against an independent model.

The reference (tests/independent_model.py) reads the vehicle file with ``tomllib`` and computes
its static loads, per-wheel tyre parameters, the tyre law and the Newton-Euler balances of every
unit from the contract alone; it imports nothing from combistab. Each engine is evaluated at a
set state without stepping:

- derive/: the generated ``full.rhs`` (and ``drive_force``; on the long chains also the compiled
  C, ``CompiledRHS``) with the reference's own parameter values under derive/'s names;
- MuJoCo: ``qacc`` of ``mj_forward`` with the engine's own control callback installed (tyre and
  exact drive forces, Baumgarte term zero at u0 = V);
- Exudyn: the engine's system at the state (Exudyn's own mass matrix, ODE2 right-hand side with
  the tyre user functions, and its constraint equations evaluated at velocity level), solved
  for the accelerations at acceleration level here, since Exudyn's own initial accelerations
  leave out the constraints' velocity terms (measured: 2e-2 off at these states).

States are random and large: |phi_i| <= 0.5 rad, |v| <= 1 m/s, |r|, |dphi_i| <= 0.5 rad/s, at
10..35 m/s, where the slip angles reach the sliding range of the tyre law. On the 6- and 8-unit
chains of the A-double's units (scenarios/_vehicle_chain.py) the parameters are random too: the
file's masses, inertias, lengths and tyre-law constants each scaled by a factor in [0.9, 1.1]
before the reference computes its loads and wheel parameters.
"""

from __future__ import annotations

import copy
import math
import shutil
import textwrap
import tomllib

import exudyn as exu
import independent_model as im
import mujoco
import numpy as np
import pytest
from combistab.derive import CompiledRHS, derive, parameter_values
from combistab.engines import make_engine, tyre_model
from combistab.engines._mujoco import _Probe, control_callback
from combistab.engines._mujoco_plugin import STATE_FIELDS
from combistab.scenarios import bundled_vehicle, load_vehicle
from combistab.scenarios._vehicle_chain import chain_vehicle, chain_vehicle_text

STEMS = ("tractor_semitrailer", "a_double")

AGREEMENT = 1e-10
"""Relative agreement of two exact formulations in double precision (max |difference| over
max |y'| per state). Measured worst over 100 states (both bundled vehicles and the six-unit
chain): full.rhs 3.4e-13, MuJoCo 2.4e-13, Exudyn 3.3e-12 (its constraints' velocity terms come
from a Richardson-extrapolated central difference, see ExudynRate); the bound is 30x Exudyn's and
~1e3x the others'. On the 6- and 8-unit chains at random parameters (120 states each): full.rhs
and the compiled C 2.6e-13 and 7.0e-13 (the round-off grows with the chain, through M's
condition), the drive force 1.1e-12 and 3.8e-12 of the largest tyre force: the bound is 140x and
26x those. A 0.1 % change of the law's shape (2 theta -> 2.002 theta in the plug-in) moves y' by
3e-4 relative and fails every comparison."""


def random_states(rng, units, count: int):
    """(speed [m/s], y) pairs at large states (module docstring).

    States where a wheel rolls at under 0.3 V are drawn again (on the six-unit chain five angles
    of 0.5 rad turn the last unit backwards, where the engines stop as diverged).
    """
    n_units, drawn = len(units), 0
    while drawn < count:
        y = np.concatenate(
            [rng.uniform(-0.5, 0.5, n_units - 1), rng.uniform(-1.0, 1.0, 1), rng.uniform(-0.5, 0.5, n_units)]
        )
        speed = rng.uniform(10.0, 35.0)
        if np.min(im.wheel_velocities(units, speed, y)[:, 0]) > 0.3 * speed:
            drawn += 1
            yield speed, y


def relative_error(value, reference) -> float:
    return float(np.max(np.abs(np.asarray(value) - reference)) / np.max(np.abs(reference)))


def mujoco_rate(engine, speed: float, y) -> np.ndarray:
    """y' from MuJoCo's qacc after mj_forward at the state (psi = 0, x' = V, y' = v), with the
    engine's plugin (its speed in the plugin state) or its callback installed."""
    n = engine._n_angles
    data = mujoco.MjData(engine.model)
    if engine.forces == "plugin":
        engine._set_state(data, speed, y)
        data.plugin_state[STATE_FIELDS.index("speed")] = speed
        mujoco.mj_forward(engine.model, data)
        assert data.plugin_state[STATE_FIELDS.index("trouble")] == 0
    else:
        probe = _Probe(len(engine._wheels))
        with control_callback(engine._control(data, probe)):
            engine._set_state(data, speed, y)
            mujoco.mj_forward(engine.model, data)
        assert probe.error is None and probe.trouble is None
    qacc = data.qacc.copy()
    # v = -sin(psi) x' + cos(psi) y', so at psi = 0: v' = y'' - r x' = y'' - r V.
    return np.concatenate([y[n + 2 :], [qacc[1] - y[n + 1] * speed, qacc[2]], qacc[3:]])


class ExudynRate:
    """y' of the Exudyn engine's system at a set state, without stepping.

    Exudyn gives M (``ComputeMassMatrix``), the ODE2 right-hand side f (``ComputeODE2RHS``: the
    tyre user functions) and the algebraic equations at velocity level g(q, q') (the hitches'
    relative marker velocities, the forward-speed row). Differentiating g(q(t), q'(t)) = 0 gives
    G q'' = gamma with G = dg/dq' (g is linear in q': exact differences) and
    gamma = -d/ds g(q + s q', q') at s = 0 (a central difference, Richardson-extrapolated from
    steps 1e-3 and 5e-4 s: truncation O(s^4), rounding ~1e-12 relative); then
    [M G^T; G 0] [q''; lambda] = [f; gamma].
    """

    def __init__(self, engine):
        self.engine = engine
        self.mbs = engine._model.mbs
        self.mbs.Assemble()
        self.solver = exu.MainSolverImplicitSecondOrder()
        self.solver.InitializeSolver(self.mbs, engine._settings(1.0, 1, 1.0))
        self.n = self.solver.GetODE2size()

    def _set(self, q, q_t) -> None:
        self.mbs.systemData.SetODE2Coordinates(q.tolist())
        self.mbs.systemData.SetODE2Coordinates_t(q_t.tolist())

    def _constraints(self, q, q_t) -> np.ndarray:
        self._set(q, q_t)
        self.solver.ComputeAlgebraicEquations(self.mbs, velocityLevel=True)
        return np.array(self.solver.GetSystemResidual())[self.n :]

    def __call__(self, speed: float, y) -> np.ndarray:
        engine, solver, n = self.engine, self.solver, self.n
        engine._control.speed = speed
        coordinates, velocities = engine.absolute_state(speed, y)
        q, q_t = coordinates.ravel(), velocities.ravel()
        self._set(q, q_t)
        solver.ComputeMassMatrix(self.mbs)
        mass = np.array(solver.GetSystemMassMatrix())
        solver.ComputeODE2RHS(self.mbs)
        force = np.array(solver.GetSystemResidual())[:n]
        unit = np.eye(n)
        g = np.column_stack(
            [
                (self._constraints(q, q_t + unit[j]) - self._constraints(q, q_t - unit[j])) / 2
                for j in range(n)
            ]
        )

        def along(step):
            return (self._constraints(q + step * q_t, q_t) - self._constraints(q - step * q_t, q_t)) / (
                2 * step
            )

        gamma = -(4 * along(5e-4) - along(1e-3)) / 3
        m = len(gamma)
        system = np.block([[mass, g.T], [g, np.zeros((m, m))]])
        acceleration = np.linalg.solve(system, np.concatenate([force, gamma]))[:n].reshape(-1, 3)
        units = len(engine.vehicle.units)
        # At heading 0: v' = Y0'' - r X0' (as for MuJoCo); r' = psi0''; dphi_i' = psi_i'' - psi_(i-1)''.
        v_rate = acceleration[0, 1] - velocities[0, 2] * velocities[0, 0]
        return np.concatenate([y[units + 1 :], [v_rate, acceleration[0, 2]], np.diff(acceleration[:, 2])])


# -- the reference itself --------------------------------------------------------------------


def test_contract_law_is_eqn1_in_the_adhesion_range_and_saturates_beyond():
    load, stiffness, mu = 30000.0, 150000.0, 0.8
    k = math.pi * stiffness / (4 * mu * load)
    for x in np.linspace(-1.0, 1.0, 41):
        # 1e-12 of mu Q: two closed forms of one function (arcsin(2x/(1+x^2)) = 2 atan x).
        assert im.lateral_force(x / k, load, stiffness, mu) == pytest.approx(
            im.eqn1_force(x / k, load, stiffness, mu), abs=1e-12 * mu * load
        )
    beyond = im.lateral_force(np.linspace(1.0, 50.0, 200) / k, load, stiffness, mu)
    assert np.all(np.diff(beyond) < 0) and -mu * load < beyond[-1] < -0.99 * mu * load
    # Slope at zero slip is -C (central difference; 1e-6 relative is its truncation error).
    h = 1e-6
    slope = (im.lateral_force(h, load, stiffness, mu) - im.lateral_force(-h, load, stiffness, mu)) / (2 * h)
    assert slope == pytest.approx(-stiffness, rel=1e-6)


def test_plugin_matches_the_contract_law_over_the_sliding_range():
    plugin = tyre_model("schallamach-turner")
    tan_slip = np.linspace(-2.0, 2.0, 401)
    for load, stiffness, mu in ((30000.0, 150000.0, 0.8), (105000.0, 480000.0, 0.36), (5000.0, 4e4, 0.9)):
        expected = im.lateral_force(tan_slip, load, stiffness, mu)
        # 1e-13 of mu Q: the same closed form evaluated by two implementations.
        assert (
            np.max(np.abs(plugin.lateral_force(tan_slip, load, stiffness, mu) - expected))
            <= 1e-13 * mu * load
        )


def test_static_loads_balance_every_unit_of_the_a_double():
    # The contract's balance, checked on the reference's own loads: each unit's axles plus its
    # loaded front hitch carry its weight plus what the next unit puts on its rear hitch.
    import tomllib

    with open(bundled_vehicle("a_double"), "rb") as file:
        units = tomllib.load(file)["units"]
    loads = im.axle_loads(units)
    total = sum(sum(unit_loads) for unit_loads in loads)
    weight = im.GRAVITY * sum(unit["mass_kg"] for unit in units)
    # 1e-12: the loads are sums and quotients of a few numbers of this size.
    assert total == pytest.approx(weight, rel=1e-12)
    assert all(load > 0 for unit_loads in loads for load in unit_loads)


@pytest.mark.parametrize("stem", STEMS)
def test_parameter_values_match_the_independent_ones(stem):
    vehicle = load_vehicle(bundled_vehicle(stem))
    theirs = {str(name): value for name, value in parameter_values(vehicle).items()}
    mine = im.parameter_dict(im.read_units(bundled_vehicle(stem)))
    # c_0 = 0 is the contract's, so derive/ has no symbol for it.
    assert set(mine) - {"c_0"} == set(theirs)
    for name, value in theirs.items():
        # 1e-14: the same few operations (weights, moment balance, the stiffness law) in another
        # order; measured 5.7e-16.
        assert mine[name] == pytest.approx(value, rel=1e-14, abs=1e-300), name


# -- derive/ ---------------------------------------------------------------------------------


@pytest.mark.parametrize("stem", STEMS)
def test_full_equations_match_the_independent_model(derived, rng, stem):
    derivation, _ = derived(stem, 3)
    units = im.read_units(bundled_vehicle(stem))
    p = derivation.parameter_vector(im.parameter_dict(units))
    for speed, y in random_states(rng, units, 100):
        reference = im.state_derivative(units, speed, y)
        assert relative_error(derivation.full.rhs(y, speed, p), reference) <= AGREEMENT
        # The drive force, in units of the largest tyre force (it vanishes in straight running
        # and is a difference of large terms); measured 1.1e-13 of it (1.2e-12 on six units).
        _, forces = im.newton_euler(units, speed, y)
        drive = derivation.full.drive_force(y, speed, p)
        assert abs(drive - im.drive_force(units, speed, y)) <= AGREEMENT * np.max(np.abs(forces))


# -- the engines -----------------------------------------------------------------------------


@pytest.mark.parametrize("forces", ["plugin", "python"])
@pytest.mark.parametrize("stem", STEMS)
def test_mujoco_accelerations_match_the_independent_model(rng, stem, forces):
    # The engine's plugin (its default) and the callback's Python twin, each alone.
    engine = make_engine("mujoco", load_vehicle(bundled_vehicle(stem)), forces=forces)
    units = im.read_units(bundled_vehicle(stem))
    for speed, y in random_states(rng, units, 100):
        assert (
            relative_error(mujoco_rate(engine, speed, y), im.state_derivative(units, speed, y)) <= AGREEMENT
        )


@pytest.mark.parametrize("stem", STEMS)
def test_exudyn_accelerations_match_the_independent_model(rng, stem):
    rate = ExudynRate(make_engine("exudyn", load_vehicle(bundled_vehicle(stem))))
    units = im.read_units(bundled_vehicle(stem))
    for speed, y in random_states(rng, units, 100):
        assert relative_error(rate(speed, y), im.state_derivative(units, speed, y)) <= AGREEMENT


# -- a six-unit chain: tractor, semitrailer, then two dolly + semitrailer pairs ---------------

_A_DOUBLE_TYRE = """
    [tyre]
    model = "schallamach-turner"
    cornering_stiffness = { law = "sine-atan", a3_N_per_rad = 171887.0, a4_N = 50000.0 }
    friction = { mu0 = 0.5, mu1_per_N = 4.0e-6 }
"""


def _unit(name, mass, inertia, cm_x, axles, *, rear_hitch=None, front_load=None) -> str:
    lines = ["[[units]]", f'name = "{name}"']
    if front_load is not None:
        lines.append(f"front_hitch_carries_load = {str(front_load).lower()}")
    lines += [f"mass_kg = {mass!r}", f"yaw_inertia_kg_m2 = {inertia!r}", f"cm_x_m = {cm_x!r}"]
    if rear_hitch is not None:
        lines.append(f"rear_hitch_x_m = {rear_hitch!r}")
    cells = ", ".join(f"{{ x_m = {x!r}, track_m = {w!r}, tyres = {n} }}" for x, w, n in axles)
    return "\n".join([*lines, f"axles = [ {cells} ]", ""])


def six_unit_text() -> str:
    """The A-double's units (tractor, semitrailer1, dolly, semitrailer2) with a second dolly +
    semitrailer pair behind, the middle semitrailer given the first one's rear hitch x."""
    dolly = (3700.0, 7080.2, -3.8999, [(-3.35, 2.05, 2), (-5.35, 2.05, 2)])
    trailer = (24300.0, 308954.7, -5.9, [(-7.9, 2.10, 6)])
    parts = [
        'name = "six-unit"',
        textwrap.dedent(_A_DOUBLE_TYRE),
        _unit("tractor", 10250.0, 46711.6, 0.0, [(1.4992, 2.09, 2), (-2.5858, 2.09, 8)], rear_hitch=-2.2008),
        _unit("semitrailer1", 22000.0, 162906.9, -7.5, [(-7.7, 2.05, 6)], rear_hitch=-10.45, front_load=True),
        _unit("dolly1", *dolly, rear_hitch=-4.3, front_load=False),
        _unit("semitrailer2", *trailer, rear_hitch=-10.45, front_load=True),
        _unit("dolly2", *dolly, rear_hitch=-4.3, front_load=False),
        _unit("semitrailer3", *trailer, front_load=True),
    ]
    return "\n".join(parts)


@pytest.fixture(scope="module")
def six_unit(tmp_path_factory):
    path = tmp_path_factory.mktemp("six-unit") / "six_unit.toml"
    path.write_text(six_unit_text())
    return path, load_vehicle(path), im.read_units(path)


def test_six_unit_file_is_a_valid_vehicle(six_unit):
    _, vehicle, units = six_unit
    assert len(vehicle.units) == len(units) == 6
    assert [len(unit.wheels) for unit in units] == [4, 2, 4, 2, 4, 2]


def test_six_unit_engine_accelerations_match_the_independent_model(six_unit, rng):
    _, vehicle, units = six_unit
    mujoco_engine = make_engine("mujoco", vehicle)
    exudyn_rate = ExudynRate(make_engine("exudyn", vehicle))
    for speed, y in random_states(rng, units, 50):
        reference = im.state_derivative(units, speed, y)
        assert relative_error(mujoco_rate(mujoco_engine, speed, y), reference) <= AGREEMENT
        assert relative_error(exudyn_rate(speed, y), reference) <= AGREEMENT


# -- long chains at random parameters: 6 and 8 units ------------------------------------------

PARAMETER_SPREAD = 0.1
"""Each file value is scaled by a factor in [1 - spread, 1 + spread] (module docstring)."""


def perturbed_document(document: dict, rng) -> dict:
    """A copy of a vehicle file's dict with its masses, inertias, lengths (mass centres, hitches,
    axle x and track) and tyre-law constants scaled by random factors, drawn again until every
    axle load is positive (the contract rejects a load <= 0; 18 % of the 8-unit draws lift a
    dolly's rear axle)."""
    while True:
        result = copy.deepcopy(document)

        def scaled(table: dict, keys) -> None:
            for key in keys:
                if key in table:
                    table[key] *= rng.uniform(1.0 - PARAMETER_SPREAD, 1.0 + PARAMETER_SPREAD)

        for unit in result["units"]:
            scaled(unit, ("mass_kg", "yaw_inertia_kg_m2", "cm_x_m", "rear_hitch_x_m"))
            for axle in unit["axles"]:
                scaled(axle, ("x_m", "track_m"))
        stiffness = result["tyre"]["cornering_stiffness"]
        scaled(stiffness, [key for key in stiffness if key != "law"])
        scaled(result["tyre"]["friction"], list(result["tyre"]["friction"]))
        if all(load > 0 for unit_loads in im.axle_loads(result["units"]) for load in unit_loads):
            return result


@pytest.mark.parametrize("evaluator", ["python", "compiled"])
@pytest.mark.parametrize("n_units", [6, pytest.param(8, marks=pytest.mark.slow)], ids=lambda n: f"{n}-units")
def test_long_chain_full_equations_match_the_independent_model(n_units, evaluator, derivation_cache, rng):
    # The cold order-3 derivation dominates (2 shared cores, loaded): 6 units 4 s (shared with
    # the 6-unit truncation test through the session cache), 8 units 11 s, hence slow; gcc adds
    # 1-2 s, the 120 checks below < 0.5 s.
    if evaluator == "compiled" and shutil.which("gcc") is None:
        pytest.skip("gcc is not installed")
    derivation = derive(chain_vehicle(n_units), order=3, cache_dir=derivation_cache)
    rhs = derivation.full.rhs if evaluator == "python" else CompiledRHS(derivation)
    # The file as the reference reads it; the derivation is symbolic, so one serves every draw.
    document = tomllib.loads(chain_vehicle_text(n_units))
    assert len(document["units"]) == n_units
    for draw in range(6):
        units = im.vehicle_units(document if draw == 0 else perturbed_document(document, rng))
        p = derivation.parameter_vector(im.parameter_dict(units))
        for speed, y in random_states(rng, units, 20):
            assert relative_error(rhs(y, speed, p), im.state_derivative(units, speed, y)) <= AGREEMENT
            if evaluator == "python":
                # The drive force in units of the largest tyre force (as for the bundled ones).
                _, forces = im.newton_euler(units, speed, y)
                drive = derivation.full.drive_force(y, speed, p)
                assert abs(drive - im.drive_force(units, speed, y)) <= AGREEMENT * np.max(np.abs(forces))
