"""Mutation testing of the numerical core: does the default test run notice a single-point change?

Run from the repository root (nothing under the repository is modified)::

    .venv/bin/python tests/mutation.py                 # every mutant, then the score and survivors
    .venv/bin/python tests/mutation.py --list          # the mutants, one line each
    .venv/bin/python tests/mutation.py --only N1 X1    # some of them
    .venv/bin/python tests/mutation.py --slow          # with the tests marked slow (all of CI's run)

Each mutant is one textual replacement (a constant changed by 1e-3 relative, a sign flipped, a
factor, an index off by one) in one module of the tyre law, the static loads, the series
truncation, the normal form, Kane's equations (where the tyre forces act) or an engine's force
application. The driver copies the working tree (uncommitted edits included; without .git, the
venvs, caches and reports/'s output folders) into a temporary folder and points the
``combistab`` namespace package at the copy: a shim folder on PYTHONPATH holds
``combistab/derive -> copy/derive``, ... (PYTHONPATH's entries are searched before the venv's
editable finder, which sits at the end of sys.meta_path). It checks that the unmutated copy
passes the mapped tests; then for each mutant it writes the mutated module into the copy, runs
the test files mapped to that module (:data:`TESTS`; ``pytest -x``: the first failure kills the
mutant) and restores the module. Derivations go to a cache of the copy's own
(COMBISTAB_CACHE); they are keyed by derive/'s and the tyre law's source, so a mutant of either
derives cold, and one of the engines reuses the unmutated derivation.

A mutant survives when every mapped test passes. A survivor is either a gap in the tests or an
equivalent mutant (one that cannot change any result), marked ``equivalent=`` with the reason;
the score is killed / (total - equivalent), and the exit status is 1 when any other mutant
survives (0 otherwise). ``--list`` shows the mutants, :data:`TESTS` the test files run for each
module.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("derive", "engines", "scenarios", "reports")
"""The folders mapped to ``combistab.<name>`` (pyproject.toml [tool.setuptools.package-dir])."""

_IGNORED_ANYWHERE = shutil.ignore_patterns(
    "__pycache__", "*.pyc", ".pytest_cache", ".ruff_cache", "*.egg-info"
)


def _ignored(folder: str, names: list[str]) -> set[str]:
    """What copy_tree leaves out: .git, venvs, build outputs, caches and reports/'s output folders
    (.gitignore's entries), not reports/'s modules (the combistab.reports package)."""
    ignored = set(_IGNORED_ANYWHERE(folder, names))
    here = Path(folder).resolve()
    if here == ROOT:
        ignored |= {n for n in names if n in (".git", "build", "dist") or n.startswith(".venv")}
    elif here == ROOT / "reports":
        ignored |= {n for n in names if (here / n).is_dir()}
    return ignored


@dataclass(frozen=True)
class Mutant:
    id: str
    path: str
    old: str
    new: str
    what: str
    equivalent: str = ""
    """Why the mutant cannot change any result, if it cannot (it is expected to survive)."""


def _independent(*names: str) -> list[str]:
    """Those of the independent model's test files (issue 16 items 3-4) that exist."""
    return [f"tests/{name}.py" for name in names if (ROOT / "tests" / f"{name}.py").exists()]


MODEL = "test_independent_model"
NORMAL_FORM = "test_independent_normal_form"


# Test files per mutated module, cheapest and most sensitive first (pytest -x stops at the first
# failure, so a killed mutant costs little; a survivor runs them all).
TYRE_TESTS = [
    "tests/test_tyre_schallamach_turner.py",
    "tests/test_tyre_laws.py",
    *_independent(MODEL, NORMAL_FORM),
    "tests/test_derive_newton_euler.py",
    "tests/test_predict_vehicle.py",
    "tests/test_engines_cross.py",
    "tests/test_engines_mujoco.py",
    "tests/test_engines_exudyn.py",
]
LOADS_TESTS = [
    "tests/test_static_loads.py",
    "tests/test_bundled_vehicles.py",
    *_independent(MODEL, NORMAL_FORM),
    "tests/test_predict_vehicle.py",
    "tests/test_engines_cross.py",
]
SERIES_TESTS = [
    "tests/test_derive_series.py",
    "tests/test_derive_truncation.py",
    "tests/test_predict_vehicle.py",
    "tests/test_predict_bautin.py",
    "tests/test_engines_native.py",
]
NORMAL_FORM_TESTS = [
    "tests/test_predict_bautin.py",
    *_independent(NORMAL_FORM),
    "tests/test_predict_vehicle.py",
    "tests/test_predict_closed_form.py",
    "tests/test_predict_sweep.py",
    "tests/test_engines_threshold.py",
    "tests/test_continuation.py",
]
KANE_TESTS = [
    "tests/test_lateral_measures.py",
    "tests/test_derive_chain_kane.py",
    "tests/test_derive_newton_euler.py",
    *_independent(MODEL, NORMAL_FORM),
    "tests/test_engines_native.py",
    "tests/test_predict_vehicle.py",
    "tests/test_engines_mujoco.py",
    "tests/test_engines_exudyn.py",
]
# The chain route is the default: every test that derives sees it.
CHAIN_KANE_TESTS = [
    "tests/test_derive_chain_kane.py",
    *_independent(MODEL, NORMAL_FORM),
    "tests/test_derive_newton_euler.py",
    "tests/test_engines_native.py",
    "tests/test_predict_vehicle.py",
]
EXUDYN_TESTS = [
    *_independent(MODEL),
    "tests/test_engines_exudyn.py",
    "tests/test_engines_exudyn_lateral.py",
    "tests/test_engines_cross.py",
]
MUJOCO_TESTS = [
    *_independent(MODEL),
    "tests/test_engines_mujoco.py",
    "tests/test_engines_mujoco_plugin.py",
    "tests/test_engines_mujoco_lateral.py",
    "tests/test_engines_cross.py",
]
LATERAL_TESTS = ["tests/test_lateral_measures.py"]
PLUGIN_TESTS = [
    "tests/test_engines_mujoco_plugin.py",
    "tests/test_engines_mujoco_lateral.py",
    "tests/test_engines_mujoco.py",
    *_independent(MODEL),
    "tests/test_engines_cross.py",
]

TESTS = {
    "engines/_schallamach_turner.py": TYRE_TESTS,
    "scenarios/_static_loads.py": LOADS_TESTS,
    "derive/_series.py": SERIES_TESTS,
    "derive/_normal_form.py": NORMAL_FORM_TESTS,
    "derive/_kane.py": KANE_TESTS,
    "derive/_chain_kane.py": CHAIN_KANE_TESTS,
    "engines/_native.py": ["tests/test_engines_native.py"],
    "engines/_exudyn.py": EXUDYN_TESTS,
    "engines/_mujoco.py": MUJOCO_TESTS,
    "engines/_mujoco_tyre_plugin.c": PLUGIN_TESTS,
    "engines/_chain_motion.py": LATERAL_TESTS,
    "derive/_steer_response.py": LATERAL_TESTS,
    "derive/_lateral_signals.py": LATERAL_TESTS,
}

T, L = "engines/_schallamach_turner.py", "scenarios/_static_loads.py"
S, N = "derive/_series.py", "derive/_normal_form.py"
CK = "derive/_chain_kane.py"
K, NAT, EX, MJ = "derive/_kane.py", "engines/_native.py", "engines/_exudyn.py", "engines/_mujoco.py"
PL = "engines/_mujoco_tyre_plugin.c"

MUTANTS = [
    # -- the tyre law (the full law and its series) --
    Mutant("T1", T,
           "(m.sin(2 * theta) + 2 * theta)",
           "(m.sin(2.002 * theta) + 2 * theta)",
           "full law: sin(2.002 theta)"),
    Mutant("T2", T,
           "m.atan(k * tan_slip)",
           "m.atan(1.001 * k * tan_slip)",
           "full law: theta = atan(1.001 K t)"),
    Mutant("T3", T,
           "return m.pi * cornering_stiffness_N_per_rad / (4 * mu * load_N)",
           "return m.pi * cornering_stiffness_N_per_rad / (4.004 * mu * load_N)",
           "K / 1.001"),
    Mutant("T4", T,
           "coefficient(g) * k ** (2 * i + 1)",
           "coefficient(g) * k ** (2 * i + 1) * (1 + 1e-3 * i)",
           "series: s_3 x 1.001, s_5 x 1.002"),
    Mutant("T5", T, "range((order + 1) // 2)", "range((order - 1) // 2)", "series: highest odd term dropped"),
    Mutant("T6", T,
           "-(mu * load_N / m.pi) * (m.sin",
           "-(1.001 * mu * load_N / m.pi) * (m.sin",
           "full law: mu Q x 1.001 (saturation level)"),
    # -- static loads --
    Mutant("L1", L,
           "STANDARD_GRAVITY_M_PER_S2 = 9.80665",
           "STANDARD_GRAVITY_M_PER_S2 = 9.81646",
           "g x 1.001"),
    Mutant("L2", L,
           "moment = weight * unit.cm_x_m + rear_load * rear_x",
           "moment = weight * unit.cm_x_m - rear_load * rear_x",
           "rear-hitch moment sign"),
    Mutant("L3", L,
           "applied = weight + rear_load",
           "applied = weight + 1.001 * rear_load",
           "hitch load x 1.001 in W + R"),
    Mutant("L4", L,
           "rear_load = loads.front_hitch_load_N or 0.0",
           "rear_load = 1.001 * (loads.front_hitch_load_N or 0.0)",
           "hitch load passed forward x 1.001"),
    Mutant("L5", L,
           "loads = [applied - sum(given), *given]",
           "loads = [applied - sum(given[1:]), *given]",
           "indeterminate unit: first axle left out of the hitch's share"),
    # -- series truncation --
    Mutant("R1", S,
           "for d in range(order - degree(key_a) + 1):",
           "for d in range(order - degree(key_a)):",
           "products: top-order terms dropped"),
    Mutant("R2", S,
           "terms = [Rational((-1) ** k) for k in range(space.order + 1)]",
           "terms = [Rational((-1) ** k) for k in range(space.order)]",
           "1/(a+b): last term dropped"),
    Mutant("R3", S,
           "binomial = binomial * (exponent - k) / (k + 1)",
           "binomial = binomial * (exponent - k) / (k + 2)",
           "rational power: binomial coefficient off by one"),
    Mutant("R4", S, "if k * m > space.order:", "if k * m >= space.order:", "powers: truncation off by one"),
    Mutant("R5", S,
           'c[k] = Rational((-1) ** (k // 2), k)',
           'c[k] = Rational((-1) ** (k // 2 + 1), k) if k > 1 else 1',
           "atan series: sign of the cubic and higher terms"),
    Mutant("R6", S,
           "return space.linear_sum([(cos_delta, cos_a), (sin_delta, (-sin_a[0], sin_a[1]))])",
           "return space.linear_sum([(cos_delta, cos_a), (sin_delta, sin_a)])",
           "cos(a + d): sign of sin a sin d"),
    # -- normal form --
    Mutant("N1", N, "c1 = 0.5 * np.vdot(p, c3_qqqb)", "c1 = 0.5005 * np.vdot(p, c3_qqqb)", "c1 x 1.001"),
    Mutant("N2", N,
           "+ 3 * multilinear(cubic, 3, q, q, np.conj(h21))",
           "+ 3.003 * multilinear(cubic, 3, q, q, np.conj(h21))",
           "c2: C(q, q, conj h21) term x 1.001"),
    Mutant("N3", N,
           "+ 6 * multilinear(cubic, 3, q, qb, h21)",
           "+ 6.006 * multilinear(cubic, 3, q, qb, h21)",
           "c2: C(q, conj q, h21) term x 1.001"),
    Mutant("N4", N,
           "+ multilinear(cubic, 3, qb, qb, h30)",
           "+ 1.001 * multilinear(cubic, 3, qb, qb, h30)",
           "c2: C(conj q, conj q, h30) term x 1.001"),
    Mutant("N5", N,
           "c2 = complex(np.vdot(p, total) / 12)",
           "c2 = complex(np.vdot(p, total) / 12.012)",
           "c2 / 1.001"),
    Mutant("N6", N,
           "np.linalg.solve(3j * omega * identity - a,",
           "np.linalg.solve(3.003j * omega * identity - a,",
           "h30: 3.003 i omega"),
    Mutant("N7", N,
           "rhs = np.concatenate([c3_qqqb - 2 * c1 * q, [0.0]])",
           "rhs = np.concatenate([c3_qqqb - 2.002 * c1 * q, [0.0]])",
           "h21: 2.002 c1 q",
           equivalent="the bordered solve returns the multiplier s = <p, rhs> of its column q and "
           "solves (i omega - A) h21 = rhs - s q: any multiple of q added to rhs goes into s, so "
           "h21 is unchanged (measured: K5 equal to 4e-15 relative on both bundled vehicles)"),
    Mutant("N8", N, "bordered[n, :n] = np.conj(p)", "bordered[n, :n] = p", "h21 border: p instead of conj p"),
    Mutant("N9", N,
           "p = p / np.conj(np.vdot(p, q))",
           "p = p / np.vdot(p, q)",
           "<p, q> normalised to its conjugate"),
    Mutant("N10", N,
           "multilinear(quintic, 5, q, q, q, qb, qb)",
           "1.001 * multilinear(quintic, 5, q, q, q, qb, qb)",
           "c2: E term x 1.001"),
    Mutant("N11", N,
           "c1 = 0.5 * np.vdot(p, c3_qqqb)",
           "c1 = 1.0 * np.vdot(p, c3_qqqb)",
           "c1 doubled (the issue's broken normalization)"),
    # -- Kane's equations: where the tyre force acts (native and truncated) --
    Mutant("K1", K,
           "numerators.append(velocity.dot(frame.y))",
           "numerators.append(1.001 * velocity.dot(frame.y))",
           "tan slip x 1.001"),
    Mutant("K2", K,
           "loads.append((location, unit_forces[k] * frame.y))",
           "loads.append((location, 1.001 * unit_forces[k] * frame.y))",
           "tyre force applied x 1.001"),
    Mutant("K3", K,
           "inertial_part -= unit_forces[k] * frame.y.dot(heading_axis)",
           "inertial_part += unit_forces[k] * frame.y.dot(heading_axis)",
           "drive force: tyre share's sign"),
    Mutant("K4", K,
           "location = origin.locatenew(point.name, point.x * frame.x + point.y * frame.y)",
           "location = origin.locatenew(point.name, 1.001 * point.x * frame.x + point.y * frame.y)",
           "wheel x x 1.001 (slip and lever arm)"),
    Mutant("K5", K,
           "me.inertia(frame, 0, 0, body.yaw_inertia)",
           "me.inertia(frame, 0, 0, 1.0001 * body.yaw_inertia)",
           "yaw inertia x 1.0001 (as X1, for native)"),
    # -- Kane's method along the chain (the default route) --
    Mutant("C1", CK, "_add(vector, i, _X, -w * y)", "_add(vector, i, _X, w * y)",
           "partial velocity of an off-centre point: sign of its y lever"),
    Mutant("C2", CK, "_add(vector, 0, _Y, speed * omega[0])", "_add(vector, 0, _Y, 1.001 * speed * omega[0])",
           "V r acceleration term x 1.001"),
    Mutant("C3", CK, "_add(vector, j, _X, -hitch[j] * omega[j] ** 2)",
           "_add(vector, j, _X, hitch[j] * omega[j] ** 2)", "centripetal term of a hitch: sign"),
    Mutant("C4", CK, "return int(k == 1 or 2 <= k <= i + 1)", "return int(k == 1 or 2 <= k <= i)",
           "partial yaw rate: the body's own joint rate left out"),
    Mutant("C5", CK, "return self._sin[key] if b > a else -self._sin[key]", "return self._sin[key]",
           "sin of a relative heading made symmetric"),
    Mutant("C6", CK, "drive.append(-unit_forces[t] *", "drive.append(unit_forces[t] *",
           "drive force: tyre share's sign"),
    Mutant("C7", CK, "+ bodies[i].yaw_inertia * partial_yaw_rate(i, k) * partial_yaw_rate(i, col)",
           "+ 1.0001 * bodies[i].yaw_inertia * partial_yaw_rate(i, k) * partial_yaw_rate(i, col)",
           "yaw inertia x 1.0001 in M"),
    Mutant("C8", CK, "denominators.append(headings.dot(velocity_p, {(i, _X): sympy.Integer(1)}))",
           "denominators.append(headings.dot(velocity_p, {(0, _X): sympy.Integer(1)}))",
           "slip denominator in the towing unit's frame"),
    # -- native / truncated engines --
    Mutant("E0", NAT,
           "out = a @ y + b @ module.monomial_vector(y, 3)",
           "out = a @ y + 1.001 * b @ module.monomial_vector(y, 3)",
           "truncated engine: cubic terms x 1.001"),
    # -- Exudyn --
    Mutant("X1", EX,
           "inertia=unit.yaw_inertia_kg_m2)",
           "inertia=unit.yaw_inertia_kg_m2 * 1.0001)",
           "yaw inertia x 1.0001"),
    Mutant("X2", EX,
           "ObjectRigidBody2D(nodeNumber=node, mass=unit.mass_kg,",
           "ObjectRigidBody2D(nodeNumber=node, mass=unit.mass_kg * 1.001,",
           "mass x 1.001"),
    Mutant("X3", EX,
           "c * q_t[1] - s * q_t[0] + wheel.a * q_t[2], c, s",
           "c * q_t[1] - s * q_t[0] + 1.001 * wheel.a * q_t[2], c, s",
           "wheel lateral velocity: a psi' x 1.001"),
    Mutant("X4", EX,
           "esym.Vector([-s, c, wheel.a])",
           "esym.Vector([-s, c, 1.001 * wheel.a])",
           "tyre moment arm x 1.001"),
    Mutant("X5", EX,
           "- wheel.b * q_t[2], c * q_t[1]",
           "- 1.001 * wheel.b * q_t[2], c * q_t[1]",
           "wheel longitudinal velocity: b psi' x 1.001"),
    Mutant("X6", EX, "out[2] += wheel.a * force", "out[2] += 1.001 * wheel.a * force",
           "python tyre twin: moment arm x 1.001"),
    # -- MuJoCo --
    Mutant("M1", MJ,
           "t = (v + r * x) / longitudinal",
           "t = (v + 1.001 * r * x) / longitudinal",
           "tan slip: r x x 1.001"),
    Mutant("M2", MJ, "moment += x * s", "moment += 1.001 * x * s", "tyre moment arm x 1.001"),
    Mutant("M3", MJ,
           "longitudinal = u - r * y",
           "longitudinal = u - 1.001 * r * y",
           "wheel longitudinal velocity: r y x 1.001"),
    Mutant("M4", MJ,
           "drive = (probe.speed_rate - v0 * r0 -",
           "drive = (probe.speed_rate + v0 * r0 -",
           "drive force: sign of v r"),
    # -- the MuJoCo engine plugin (C): kinematics, force application, drive, projection --
    Mutant("P1", PL,
           ": (v + r * w->x) / longitudinal;",
           ": (v + 1.001 * r * w->x) / longitudinal;",
           "plugin: tan slip r x x 1.001"),
    Mutant("P2", PL, "moment += w->x * s;", "moment += 1.001 * w->x * s;", "plugin: tyre moment arm x 1.001"),
    Mutant("P3", PL,
           "mjtNum force[3] = {lateral * R[1], lateral * R[4], lateral * R[7]};",
           "mjtNum force[3] = {lateral * R[0], lateral * R[3], lateral * R[6]};",
           "plugin: tyre force along the unit's x axis instead of y"),
    Mutant("P4", PL,
           "drive = (state[STATE_RATE] - v0 * r0 -",
           "drive = (state[STATE_RATE] + v0 * r0 -",
           "plugin: drive force, sign of v r"),
    Mutant("P5", PL,
           "d->qvel[i] -= solution[i] * scale;",
           "d->qvel[i] -= 0.5 * solution[i] * scale;",
           "plugin: half the speed projection after each step"),
    Mutant("P6", PL,
           "state[STATE_RATE] = -tyres->baumgarte * error;",
           "state[STATE_RATE] = tyres->baumgarte * error;",
           "plugin: Baumgarte correction with the wrong sign",
           equivalent="the projection after each step leaves u0 - V at rounding (<= 7e-15 m/s, "
           "measured), so the correction a = -+beta (u0 - V) is ~1e-12 m/s^2 of either sign"),
    Mutant("P7", PL,
           "((v + r * w->x) * cos_delta - longitudinal * sin_delta) /",
           "((v + r * w->x) * cos_delta - 1.001 * longitudinal * sin_delta) /",
           "plugin: steered slip, delta's term x 1.001"),
    # -- the steer input and the lateral measures (issue 13) --
    Mutant("X7", EX,
           "return (u_y - u_x * tan_delta) / (u_x + u_y * tan_delta)",
           "return (u_y - 1.001 * u_x * tan_delta) / (u_x + u_y * tan_delta)",
           "exudyn: steered slip, delta's term x 1.001"),
    Mutant("K6", K,
           "return (numerator * c - denominator * s) / (denominator * c + numerator * s)",
           "return (numerator * c - 1.001 * denominator * s) / (denominator * c + numerator * s)",
           "derive: steered slip, delta's term x 1.001"),
    Mutant("S1", "engines/_chain_motion.py",
           "acceleration + x * (omega_rate * ey - omega**2 * ex)",
           "acceleration + 1.001 * x * (omega_rate * ey - omega**2 * ex)",
           "native motion: lever arm of a point's acceleration x 1.001"),
    Mutant("S2", "derive/_steer_response.py",
           "speed_term[r_row] = self.speed_mps",
           "speed_term[r_row] = 1.001 * self.speed_mps",
           "linear model: the V r term of the lateral acceleration x 1.001"),
    Mutant("S3", "derive/_lateral_signals.py",
           "ratio = float(np.mean(values[:-2] / values[2:]))",
           "ratio = float(np.mean(values[:-2] / values[1:-1]))",
           "peak-ratio rule: A_i / A_i+1 where the rule says A_i / A_i+2"),
    # -- at the goal's threshold: a 1e-4 relative change of K3, K5, the loads, the law's shape --
    Mutant("G1", T,
           "(m.sin(2 * theta) + 2 * theta)",
           "(m.sin(2.0002 * theta) + 2 * theta)",
           "full law: sin(2.0002 theta)"),
    Mutant("G2", N, "c1 = 0.5 * np.vdot(p, c3_qqqb)", "c1 = 0.50005 * np.vdot(p, c3_qqqb)", "c1 x 1.0001"),
    Mutant("G3", N,
           "c2 = complex(np.vdot(p, total) / 12)",
           "c2 = complex(np.vdot(p, total) / 12.0012)",
           "c2 / 1.0001"),
    Mutant("G4", L,
           "STANDARD_GRAVITY_M_PER_S2 = 9.80665",
           "STANDARD_GRAVITY_M_PER_S2 = 9.80763",
           "g x 1.0001"),
]


def copy_tree(destination: Path) -> Path:
    """The working tree (uncommitted edits included) under ``destination/tree``, and its shim."""
    tree = destination / "tree"
    shutil.copytree(ROOT, tree, ignore=_ignored, symlinks=True)
    shim = destination / "_shim" / "combistab"
    shim.mkdir(parents=True)
    for name in PACKAGES:
        (shim / name).symlink_to(tree / name, target_is_directory=True)
    return tree


def environment(destination: Path) -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(p for p in (str(destination / "_shim"), env.get("PYTHONPATH")) if p)
    env["COMBISTAB_CACHE"] = str(destination / "cache")
    env["PYTHONDONTWRITEBYTECODE"] = "1"  # no stale .pyc of a mutant of the same size and mtime
    return env


def run_tests(
    tree: Path, env: dict[str, str], files: list[str], *, slow: bool, timeout_s: float
) -> tuple[str, float, str]:
    """("passed" | "failed" | "error" | "timeout", seconds, what decided it).

    What decided it: the first failing test (pytest's summary, from the addopts' -ra), else
    pytest's last line."""
    command = [sys.executable, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider", *files]
    if slow:
        command += ["-m", ""]  # overrides the addopts' -m 'not slow'
    start = time.perf_counter()
    try:
        done = subprocess.run(command, cwd=tree, env=env, capture_output=True, text=True, timeout=timeout_s)
    except subprocess.TimeoutExpired:
        return "timeout", time.perf_counter() - start, ""
    seconds = time.perf_counter() - start
    lines = done.stdout.strip().splitlines()
    failed = [line.split(" - ")[0] for line in lines if line.startswith(("FAILED ", "ERROR "))]
    outcome = {0: "passed", 1: "failed"}.get(done.returncode, "error")
    return outcome, seconds, (failed[0] if failed else lines[-1] if lines else "")


def check_shim(tree: Path, env: dict[str, str]) -> None:
    probe = "import combistab.derive as d, combistab.engines as e; print(d.__file__, e.__file__)"
    command = [sys.executable, "-c", probe]
    out = subprocess.run(command, cwd=tree, env=env, capture_output=True, text=True, check=True)
    files = out.stdout.split()
    if not all(Path(f).resolve().is_relative_to(tree.resolve()) for f in files):
        raise SystemExit(f"mutation: combistab is not imported from the copy {tree}: {files}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", nargs="+", metavar="ID", help="run only these mutants")
    parser.add_argument("--list", action="store_true", help="list the mutants and exit")
    parser.add_argument("--slow", action="store_true", help="include the tests marked slow")
    parser.add_argument("--no-baseline", action="store_true", help="skip the unmutated run")
    parser.add_argument(
        "--timeout", type=float, default=900.0, help="per mutant [s] (a timeout counts as killed)"
    )
    parser.add_argument("--keep", type=Path, help="use (and keep) this folder instead of a temporary one")
    args = parser.parse_args(argv)

    mutants = MUTANTS
    if args.only:
        unknown = sorted(set(args.only) - {m.id for m in MUTANTS})
        if unknown:
            parser.error(f"unknown mutants {unknown}; valid: {[m.id for m in MUTANTS]}")
        mutants = [m for m in MUTANTS if m.id in args.only]
    for m in mutants:
        count = (ROOT / m.path).read_text().count(m.old)
        if count != 1:
            raise SystemExit(f"mutation: {m.id}: {m.old!r} occurs {count} times in {m.path}, not once")
    if args.list:
        for m in mutants:
            print(f"{m.id:4} {m.path:34} {m.what}")
        return 0

    holder = tempfile.TemporaryDirectory(prefix="combistab-mutation-") if args.keep is None else None
    destination = Path(holder.name) if holder else args.keep.resolve()
    if args.keep and (destination / "tree").exists():
        shutil.rmtree(destination / "tree")
        shutil.rmtree(destination / "_shim", ignore_errors=True)
    destination.mkdir(parents=True, exist_ok=True)
    try:
        tree = copy_tree(destination)
        env = environment(destination)
        check_shim(tree, env)
        print(f"mutation: copy in {tree}; {len(mutants)} mutants", flush=True)
        if not args.no_baseline:
            files = sorted({f for m in mutants for f in TESTS[m.path]})
            outcome, seconds, why = run_tests(tree, env, files, slow=args.slow, timeout_s=3 * args.timeout)
            print(f"baseline (unmutated): {outcome} in {seconds:.0f} s", flush=True)
            if outcome != "passed":
                print(why)
                print("mutation: the unmutated copy fails its tests; no score", file=sys.stderr)
                return 1
        survivors, results = [], []
        for m in mutants:
            path = tree / m.path
            original = path.read_text()
            path.write_text(original.replace(m.old, m.new))
            try:
                outcome, seconds, why = run_tests(
                    tree, env, TESTS[m.path], slow=args.slow, timeout_s=args.timeout
                )
            finally:
                path.write_text(original)
            killed = outcome != "passed"
            results.append((m, outcome))
            if not killed:
                survivors.append(m)
            verdict = "killed" if killed else "SURVIVED"
            print(f"{m.id:4} {verdict:8} {outcome:7} {seconds:5.0f} s  {m.what}\n       by {why}", flush=True)
        errors = [m.id for m, outcome in results if outcome in ("error", "timeout")]
        killed = len(results) - len(survivors)
        equivalent = [m for m in survivors if m.equivalent]
        countable = len(results) - len(equivalent)
        print(
            f"\nmutation score: {killed}/{countable} killed ({100 * killed / max(countable, 1):.0f} %), "
            f"not counting {len(equivalent)} equivalent mutants ({killed}/{len(results)} of all)"
        )
        if errors:
            print(f"killed by an error or a timeout rather than a failing assertion: {', '.join(errors)}")
        for m in survivors:
            kind = "survived (equivalent)" if m.equivalent else "SURVIVED"
            print(f"  {kind}: {m.id} {m.path}: {m.what}\n      {m.old!r} -> {m.new!r}")
            if m.equivalent:
                print(f"      {m.equivalent}")
        for m in results:
            if m[0].equivalent and m[1] != "passed":
                print(f"  note: {m[0].id} is marked equivalent but was killed ({m[1]})")
        return 0 if len(survivors) == len(equivalent) else 1
    finally:
        if holder:
            holder.cleanup()


if __name__ == "__main__":
    sys.exit(main())
