"""A batch's simulation cases, as the recording groups them: one case is one loading, speed and
disturbance, run by one or more engines.

Each case is named in words (``d1=0.50 m`` / ``V=24 m/s``, through
:func:`~combistab.scenarios.loading_path_segment`), never by the run's key, and carries what the
recording overlays: every engine's articulation angles, their difference from the reference engine
(:data:`REFERENCE_ENGINE`, else the case's first engine) and the linear prediction of phi_1's
envelope, clipped to the simulated range (:func:`clipped_envelope`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

REFERENCE_ENGINE = "native"
"""The engine every other engine of a case is compared with (the full equations, DOP853)."""

ENVELOPE_MARGIN = 1.15
"""The envelope is drawn up to this many times the largest simulated |phi_i| of its case."""


def escape(segment: str) -> str:
    """``segment`` as one rerun entity-path part (spaces, "=" and "/" escaped)."""
    import rerun as rr

    return rr.escape_entity_path_part(segment)


def entity_path(*segments: str) -> str:
    """An absolute entity path from unescaped parts: ``entity_path("cases", "V=24 m/s")``."""
    return "/" + "/".join(escape(s) for s in segments)


def speed_segment(run) -> str:
    """A simulate run's speed as a path part: ``V=24 m/s``, or ``V=V_c+2 m/s`` for a run given
    relative to its loading's V_c (``V=V_c`` at it; the absolute speed depends on the loading)."""
    offset = run.parameters.get("speed_relative_to_critical_mps")
    if offset is not None:
        return f"V=V_c{'-' if offset < 0 else '+'}{abs(offset):g} m/s" if offset else "V=V_c"
    return f"V={run.parameters['speed_mps']:g} m/s"


def disturbance_segment(run) -> str:
    """A simulate run's disturbance as a path part: ``phi_1=0.01`` (rad or rad/s)."""
    items = (run.parameters.get("disturbance") or {}).items()
    return ",".join(f"{state}={value:g}" for state, value in items) or "no disturbance"


@dataclass(frozen=True)
class Case:
    """One loading, speed and disturbance; ``runs``: engine -> stored simulate run with samples."""

    loading: str
    speed: str
    disturbance: str | None
    title: str
    runs: dict = field(default_factory=dict)

    @property
    def segments(self) -> tuple[str, ...]:
        """The case's entity-path parts, unescaped: loading, speed (and disturbance if several)."""
        return (self.loading, self.speed) + ((self.disturbance,) if self.disturbance else ())

    def path(self, root: str, *more: str) -> str:
        """``/root/<loading>/<speed>[/<disturbance>]/more...``, escaped."""
        return entity_path(root, *self.segments, *more)

    @property
    def reference(self) -> str:
        """The engine the others are compared with."""
        return REFERENCE_ENGINE if REFERENCE_ENGINE in self.runs else next(iter(self.runs))


def simulation_cases(results, runs) -> list[Case]:
    """The cases of ``runs`` (stored simulate runs with samples), in batch order.

    The disturbance is a path part only when the batch has more than one."""
    from combistab.scenarios import loading_path_segment, loading_text

    several = len({disturbance_segment(r) for r in runs}) > 1
    cases: dict[tuple, Case] = {}
    for run in runs:
        loading = loading_path_segment(run, results.sweep)
        key = (loading, speed_segment(run), disturbance_segment(run))
        if key not in cases:
            words = [] if run.loading is None else [loading_text(run, results.sweep)]
            words.append(speed_segment(run).replace("=", " = "))
            if several:
                words.append(disturbance_segment(run))
            cases[key] = Case(loading, key[1], key[2] if several else None, ", ".join(words))
        cases[key].runs[run.parameters["engine"]] = run
    return list(cases.values())


def clipped_envelope(t: np.ndarray, envelope: np.ndarray, limit: float) -> tuple[np.ndarray, np.ndarray]:
    """(t, envelope), both (n,), up to the first sample where |envelope| exceeds ``limit`` [rad].

    The linear envelope grows without bound past V_c (to hundreds of rad in 60 s); cut at the
    simulated range it no longer rescales the plot it is drawn in."""
    over = np.flatnonzero(~(np.abs(envelope) <= limit))
    end = over[0] if len(over) else len(t)
    return t[:end], envelope[:end]


def difference(reference_t, reference_x, t, x) -> tuple[np.ndarray, np.ndarray]:
    """(t, x - x_reference) over the time both runs cover, on the reference's samples.

    ``reference_x``, ``x``: (n_t, n) and (m_t, n); a run that stopped early (diverged) is compared
    up to its last sample; other sample times are interpolated linearly."""
    end = min(reference_t[-1], t[-1])
    keep = reference_t <= end
    times = reference_t[keep]
    if len(t) >= len(times) and np.array_equal(t[: len(times)], times):
        values = x[: len(times)]
    else:
        values = np.column_stack([np.interp(times, t, x[:, k]) for k in range(x.shape[1])])
    return times, values - reference_x[keep]


def legend_corner(t: np.ndarray, values: np.ndarray):
    """Where a time-series legend covers the least: top right if the largest |value| comes in the
    first half of the run (a decaying signal), else top left (a growing one).

    ``t``: (n,) [s]; ``values``: (n,) or (n, k)."""
    import rerun.blueprint as rrb

    if not len(t):
        return rrb.Corner2D.LeftTop
    peak = np.argmax(np.max(np.abs(np.reshape(values, (len(t), -1))), axis=1))
    return rrb.Corner2D.LeftTop if t[peak] > (t[0] + t[-1]) / 2 else rrb.Corner2D.RightTop


def angles(run) -> tuple[np.ndarray, np.ndarray]:
    """(t (n_t,) [s], articulation angles (n_t, n_angles) [rad]) of a stored simulate run."""
    arrays = run.arrays()
    n = sum(1 for s in run.document["states"] if s.startswith("phi_"))
    return arrays["t"], arrays["x"][:, :n]


def largest_differences(case) -> dict[str, float]:
    """Engine -> max over t and i of |phi_i - phi_i (reference)| [rad], every engine but the
    reference, over the time both ran."""
    reference = angles(case.runs[case.reference])
    largest = {}
    for engine, run in case.runs.items():
        if engine != case.reference:
            _, delta = difference(*reference, *angles(run))
            largest[engine] = float(np.max(np.abs(delta), initial=0.0))
    return largest


def differences_text(largest: dict[str, float]) -> str:
    """ "exudyn 3.6e-04, mujoco 3.8e-08, truncated 9.4e-08" for a view's name (the reference
    implied): the full engines first, the truncated forms (an approximation) after them."""
    order = sorted(largest, key=lambda engine: engine.startswith("truncated"))
    return ", ".join(f"{engine} {largest[engine]:.1e}" for engine in order)


def loading_vehicle(results, run, cache: dict):
    """The vehicle of a run's loading: the batch's vehicle file with the run's override applied
    (built once per loading into ``cache``)."""
    import tomllib

    from combistab.scenarios._key_paths import with_value
    from combistab.scenarios._vehicle_file import vehicle_from_mapping

    loading = tuple((run.parameters.get("loading") or {}).items())
    if loading not in cache:
        document = tomllib.loads(results.vehicle_text)
        for key, value in loading:
            document = with_value(document, key, value, source="vehicle.toml")
        cache[loading] = vehicle_from_mapping(document, source="vehicle.toml")
    return cache[loading]
