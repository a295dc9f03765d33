"""The Hopf point continued in two parameters (V, d) by AUTO-07p, and the generalized-Hopf point.

d is a numeric key of the vehicle file (e.g. ``units[3].cm_x_m``, the second semitrailer's mass
centre). It changes many entries of the parameter vector p at once and nonlinearly (static loads,
load-dependent cornering stiffness and friction), so p(d) is not written symbolically: it is
interpolated (:func:`~._auto.chebyshev_curve`) at the Chebyshev points of the loading range from
:func:`~combistab.derive.vehicle_parameter_vector` of the file with the key overridden, and the
Chebyshev series is evaluated in the AUTO model (PAR(2) = d). p(d) is analytic in d (static
balance and the tyre laws are), so the interpolation converges geometrically; its error is
measured at the midpoints between the nodes and at the range's ends, reported as
``interpolation_error``: max over p's entries of |p_interp - p| / max |p_entry| over the range.

Runs (PAR(1) = V [m/s]):

1. ``equilibrium`` (IPS=1, ICP=[1]) at d = ``start`` over the speed range: the first Hopf point;
2. ``locus_up`` and ``locus_down`` (IPS=1, ISW=2, ICP=[2, 1]): the Hopf point continued in d
   both ways (d first, so that RL0/RL1 keep it inside the interpolated range). Along a Hopf
   curve AUTO evaluates the first Lyapunov coefficient (``FNGHEQ`` in its
   ``src/equilibrium.f90``, by finite differences; printed in the d. file as "GH Function", > 0
   subcritical) and labels its zeros GH: where the Hopf point turns from sub- to supercritical.

Constants: DSMAX = (upper - lower) / 100 (arclength ~ |dd| and |dV| together), DS = DSMAX / 10,
EPSL = EPSU = 1e-10, EPSS = 1e-7, UZSTOP at both ends of the range (RL0/RL1 alone stop one step
past them, where the series extrapolates), JAC=1 (the model's central-difference derivatives,
which AUTO's extended Hopf system differentiates again). On the A-double over
``units[3].cm_x_m`` in [-7.8, -4.0] m the series of degree 24 reproduces p to 1.3e-15 and AUTO's
GH point lies 3.1e-6 m from the predicted d_0 (tests).
"""

from __future__ import annotations

import math
import re
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ._auto import AUTO_DIR, AutoRun, AutoWorkspace, ParameterCurve, chebyshev_curve

_GH_FUNCTION = re.compile(r"^\s*(\d+)\s+(\d+)\s+GH\s+Function:\s*(\S+)", re.MULTILINE)


@dataclass(frozen=True)
class HopfLocus:
    """Points of the Hopf curve in (d, V), ordered by d (n points).

    loading : (n,) d; speed_mps : (n,) V_c(d); frequency_rad_s : (n,) omega(d);
    lyapunov : (n,) AUTO's first-Lyapunov test function (> 0 subcritical), NaN where not printed.
    """

    loading: np.ndarray
    speed_mps: np.ndarray
    frequency_rad_s: np.ndarray
    lyapunov: np.ndarray

    def document(self) -> dict[str, Any]:
        return {
            "loading": self.loading.tolist(),
            "speed_mps": self.speed_mps.tolist(),
            "frequency_rad_s": self.frequency_rad_s.tolist(),
            "lyapunov": [None if math.isnan(x) else x for x in self.lyapunov.tolist()],
        }


@dataclass(frozen=True)
class GeneralizedHopfResult:
    """The two-parameter continuation of one vehicle file (see the module docstring).

    ``points`` are AUTO's GH labels as (d, V [m/s]) pairs; ``exit_status`` the first non-zero
    exit status of AUTO's runs, else 0; ``interpolation_error`` as in the module docstring.
    """

    vehicle: str
    key: str
    loading_range: tuple[float, float]
    start_loading: float
    hopf_speed_at_start_mps: float | None
    degree: int
    interpolation_error: float
    locus: HopfLocus | None
    points: tuple[tuple[float, float], ...]
    exit_status: int
    run_seconds: dict[str, float]
    wall_seconds: float
    working_directory: str | None
    log: tuple[str, ...] = field(repr=False, default=())

    @property
    def generalized_hopf(self) -> tuple[float, float] | None:
        """(d_0, V_c(d_0)) of the GH point nearest the start, or None if AUTO found none."""
        if not self.points:
            return None
        return min(self.points, key=lambda p: abs(p[0] - self.start_loading))

    def document(self) -> dict[str, Any]:
        gh = self.generalized_hopf
        return {
            "vehicle": self.vehicle,
            "key": self.key,
            "loading_range": list(self.loading_range),
            "start_loading": self.start_loading,
            "hopf_speed_at_start_mps": self.hopf_speed_at_start_mps,
            "chebyshev_degree": self.degree,
            "interpolation_error": self.interpolation_error,
            "generalized_hopf": None if gh is None else {"loading": gh[0], "speed_mps": gh[1]},
            "gh_points": [{"loading": d, "speed_mps": v} for d, v in self.points],
            "locus": None if self.locus is None else self.locus.document(),
            "auto_exit_status": self.exit_status,
            "run_seconds": self.run_seconds,
            "wall_seconds": self.wall_seconds,
            "working_directory": self.working_directory,
        }


def _file_value(path: str | Path, key: str) -> float:
    from combistab.scenarios._key_paths import parse_key_path
    from combistab.scenarios._table_reader import read_toml_file

    node: Any = read_toml_file(path)
    for part in parse_key_path(key):
        node = node[part]
    return float(node)


def interpolation_error(curve: ParameterCurve, function, samples: np.ndarray) -> float:
    """max over entries of |curve(d) - function(d)| / max_d |function(d)_entry| at ``samples``."""
    exact = np.array([function(d) for d in samples])
    approximate = np.array([curve(d) for d in samples])
    scale = np.max(np.abs(exact), axis=0)
    scale[scale == 0] = 1.0
    return float(np.max(np.abs(approximate - exact) / scale))


def _lyapunov_values(run: AutoRun) -> dict[int, float]:
    """AUTO's GH test function by point number, from the run's d. file."""
    values = {}
    for match in _GH_FUNCTION.finditer(run.diagnostics):
        try:
            values[int(match.group(2))] = float(match.group(3))
        except ValueError:
            continue
    return values


def generalized_hopf(
    path: str | Path,
    key: str,
    loading_range: tuple[float, float],
    *,
    start: float | None = None,
    speed_range_mps: tuple[float, float] = (1.0, 60.0),
    degree: int = 24,
    auto_dir: str | Path = AUTO_DIR,
    keep_directory: bool = False,
) -> GeneralizedHopfResult:
    """Continue the Hopf point of the vehicle file at ``path`` in (V, key) over ``loading_range``.

    ``start`` (default: the file's own value of ``key``) is where the first Hopf point is found.
    """
    from combistab.derive import derive, vehicle_parameter_vector
    from combistab.scenarios import load_vehicle

    begin = time.perf_counter()
    lower, upper = (float(x) for x in loading_range)
    if not lower < upper:
        raise ValueError(f"loading_range must satisfy lower < upper, got {loading_range!r}")
    start = _file_value(path, key) if start is None else float(start)
    if not lower <= start <= upper:
        raise ValueError(f"start {key} = {start!r} is outside the loading range [{lower!r}, {upper!r}]")
    base = load_vehicle(path)
    derivation = derive(base, order=3)

    def parameters(d: float) -> np.ndarray:
        return vehicle_parameter_vector(derivation, load_vehicle(path, overrides={key: float(d)}))

    curve = chebyshev_curve(parameters, lower, upper, degree=degree)
    nodes = np.sort(np.cos(np.pi * (np.arange(degree + 1) + 0.5) / (degree + 1)))
    midpoints = np.concatenate(([-1.0], 0.5 * (nodes[1:] + nodes[:-1]), [1.0]))
    error = interpolation_error(curve, parameters, 0.5 * (lower + upper) + 0.5 * (upper - lower) * midpoints)

    low, high = speed_range_mps
    span = upper - lower
    workspace = AutoWorkspace(
        (derivation.directory / "model.c").read_text(),
        len(derivation.states),
        curve,
        start_speed=low,
        start_loading=start,
        auto_dir=auto_dir,
        keep=keep_directory,
    )
    tolerances = {"EPSL": 1e-10, "EPSU": 1e-10, "EPSS": 1e-7, "ITMX": 20, "ITNW": 7}
    with workspace:
        equilibrium = workspace.run(
            "equilibrium",
            {
                "IPS": 1,
                "ICP": [1],
                "ILP": 0,
                "ISP": 1,
                "MXBF": 0,
                "NMX": 2000,
                "NPR": 0,
                "DS": (high - low) / 1000,
                "DSMIN": 1e-9 * (high - low),
                "DSMAX": (high - low) / 200,
                "RL0": low,
                "RL1": high,
                **tolerances,
            },
        )
        runs = [equilibrium]
        hopf = equilibrium.labelled("HB")
        locus_solutions, points = [], []
        if hopf:
            for name, sign in (("locus_up", 1.0), ("locus_down", -1.0)):
                run = workspace.run(
                    name,
                    {
                        "IPS": 1,
                        "IRS": hopf[0].label,
                        "ISW": 2,
                        "ICP": [2, 1],
                        "ILP": 0,
                        "ISP": 2,
                        "NMX": 400,
                        "NPR": 1,
                        "DS": sign * span / 1000,
                        "DSMIN": 1e-9 * span,
                        "DSMAX": span / 100,
                        "RL0": lower,
                        "RL1": upper,
                        "UZSTOP": {2: [lower, upper]},  # exactly at the ends of the interpolated range
                        **tolerances,
                    },
                    restart="equilibrium",
                )
                runs.append(run)
                values = _lyapunov_values(run)
                for s in run.solutions:
                    locus_solutions.append((s, values.get(s.point, math.nan)))
                points += [(s.par(2), s.par(1)) for s in run.labelled("GH")]
        locus = None
        if locus_solutions:
            order = sorted(range(len(locus_solutions)), key=lambda k: locus_solutions[k][0].par(2))
            chosen = [locus_solutions[k] for k in order]
            locus = HopfLocus(
                loading=np.array([s.par(2) for s, _ in chosen]),
                speed_mps=np.array([s.par(1) for s, _ in chosen]),
                frequency_rad_s=np.array(
                    [2 * math.pi / s.par(11) if s.par(11) > 0 else math.nan for s, _ in chosen]
                ),
                lyapunov=np.array([value for _, value in chosen]),
            )
        unique = []
        for d, v in sorted(points):
            if not unique or abs(d - unique[-1][0]) > 1e-9 * span:
                unique.append((d, v))
        statuses = [r.exit_status for r in runs if r.exit_status != 0]
        kept = workspace.keep
        result = GeneralizedHopfResult(
            vehicle=base.name,
            key=key,
            loading_range=(lower, upper),
            start_loading=start,
            hopf_speed_at_start_mps=hopf[0].par(1) if hopf else None,
            degree=degree,
            interpolation_error=error,
            locus=locus,
            points=tuple(unique),
            exit_status=statuses[0] if statuses else 0,
            run_seconds={r.name: r.seconds for r in runs},
            wall_seconds=time.perf_counter() - begin,
            working_directory=str(workspace.directory) if kept else None,
            log=tuple(workspace.log),
        )
    return result
