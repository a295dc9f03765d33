"""Scenario files: a vehicle, what to vary, which studies to run, and the outputs (TOML).

A scenario expands into independent *runs* (:class:`RunSpec`), the unit of work of a batch:

========== ============================================================ =====================
study      one run per                                                  result
========== ============================================================ =====================
predict    loading value                                                V_c, omega, K3, K5,
                                                                        amplitude branches
simulate   loading value x engine x speed x disturbance                 time history
onset      loading value x engine                                       onset speed
fig5       loading value x engine x lambda                              threshold, 3 cases
cycles     loading value                                                AUTO-07p branch
gen. Hopf  the whole [vary] range (table ``generalized_hopf``)            d_0 predicted, AUTO
lateral    loading value x speed (every engine in one run)              ISO 14791 / PBS
                                                                        measures
========== ============================================================ =====================

Every problem of a file is reported at once, as ``file: key.path: value: rule`` (the vehicle
file's standard), and nothing runs. The format, with a commented example, is in the README.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass, field
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import Any

from ._fig5 import FIG5_BUDGET_S
from ._onset_study import ONSET_BUDGET_S, ONSET_DURATION_RANGE_S
from ._problems import InputFileError, InvalidInputError, Problem
from ._sweep_labels import SweepLabel
from ._table_reader import TableReader, read_toml_file

STUDIES = ("predict", "simulate", "onset", "fig5", "cycles", "generalized_hopf", "lateral")
"""The study tables a scenario may have, in the order their runs are listed."""


def engine_names() -> tuple[str, ...]:
    """Engine names valid in a scenario: the engine registry's (combistab.engines.ENGINES)."""
    from combistab.engines._registry import ENGINES

    return tuple(sorted(ENGINES))


PREDICT_SPEED_RANGE_MPS = (1.0, 60.0)
"""Where V_c is looked for [m/s] unless ``[predict] speed_range_mps`` says otherwise (also the
range of the V_c that ``[simulate] speeds_relative_to_critical_mps`` are relative to)."""

LATERAL_ENGINES = ("native", "exudyn", "mujoco")
"""The engines with a steer input, which a ``[lateral]`` study may name (all by default)."""

LATERAL_MAX_SPEED_MPS = 1000.0
"""The highest speed [m/s] of a lateral analysis (3600 km/h: far beyond any road vehicle; the
linear model is finite there, the engines run)."""

LATERAL_SPEEDS_MPS = (88 / 3.6, 100 / 3.6)
"""The standards' own speeds [m/s], the ``[lateral]`` default: 88 km/h (rearward amplification)
and 100 km/h (yaw damping, high-speed transient offtracking)."""

LATERAL_SPEED_RANGE_MPS = (1.0, 150.0)
"""Where a ``[lateral]`` study looks for the zero-damping speed [m/s] by default: wider than
[predict]'s, since a vehicle that passes PBS has V_c far above 100 km/h."""

STATE_PREFIXES = ("phi_", "dphi_")
STATE_NAMES_FIXED = ("v", "r")


@dataclass(frozen=True)
class RunSpec:
    """One run of a batch: a study, its parameters (JSON-ready) and a stable identifier.

    ``parameters`` holds everything the run needs besides the vehicle file: the loading
    override (``{"key": value}`` or empty), engine, speed, disturbance, durations. The vehicle
    file travels with the run as ``vehicle_text`` (a worker never reads the client's disk;
    ``vehicle_path`` only names it in messages), checked on arrival against ``vehicle_digest``
    (sha256 of its bytes, 16 hex digits). ``run_id`` is readable and unique within the batch;
    ``digest`` changes whenever anything the result depends on changes (so a resumed batch
    never reuses a stale result). ``version`` and ``code_digest`` are the client's (see
    :func:`code_identity`): a worker running other code refuses the run.
    """

    study: str
    run_id: str
    parameters: dict[str, Any]
    vehicle_path: str
    vehicle_digest: str
    code_digest: str = ""
    vehicle_text: str = ""
    version: str = ""

    @property
    def digest(self) -> str:
        text = json.dumps(
            [self.study, self.parameters, self.vehicle_digest, self.code_digest], sort_keys=True
        )
        return hashlib.sha256(text.encode()).hexdigest()[:16]


def code_digest() -> str:
    """sha256 of the code a run's result depends on (derive/, engines/, scenarios/ sources).

    Part of every run's digest: after a code change a resumed batch reruns everything rather
    than mixing results of two versions.
    """
    package = Path(__file__).resolve().parent.parent
    digest = hashlib.sha256()
    for folder in ("derive", "engines", "scenarios"):
        for path in sorted((package / folder).glob("*.py")):
            digest.update(f"{folder}/{path.name}".encode() + path.read_bytes())
    return digest.hexdigest()[:16]


def text_digest(text: str) -> str:
    """sha256 of ``text`` as UTF-8 (16 hex digits): a vehicle file's digest, shipped or on disk."""
    return hashlib.sha256(text.encode("utf-8")).hexdigest()[:16]


def package_version() -> str:
    """The installed combistab version ("unknown" in a source tree that is not installed)."""
    try:
        return version("combistab")
    except PackageNotFoundError:
        return "unknown"


def code_identity() -> dict[str, str]:
    """What a worker must share with the client: combistab ``version`` and ``code_digest``."""
    return {"version": package_version(), "code_digest": code_digest()}


@dataclass(frozen=True)
class Scenario:
    """A parsed, validated scenario file."""

    name: str
    description: str
    source: Path
    vehicle_path: Path
    vary_key: str | None
    vary_values: tuple[float, ...]
    studies: dict[str, dict[str, Any]]
    outputs: dict[str, bool] = field(default_factory=dict)
    vary_label: str | None = None
    vary_offset: float = 0.0
    vary_scale: float = 1.0
    vary_unit: str | None = None

    @property
    def sweep(self) -> SweepLabel:
        """How reports show this scenario's loadings (the [vary] label, offset, scale, unit)."""
        return SweepLabel(
            self.vary_key,
            self.vary_label,
            self.vary_offset,
            self.vary_scale,
            self.vary_unit,
            self.vary_values,
        )

    def runs(self) -> list[RunSpec]:
        """Every run of the batch, in a fixed order (study, loading, engine, speed, disturbance)."""
        # Bytes decoded without newline translation, so the digest is that of the file itself.
        vehicle_text = self.vehicle_path.read_bytes().decode("utf-8")
        digest = text_digest(vehicle_text)
        code, release = code_digest(), package_version()
        loadings: list[dict[str, float]] = (
            [{self.vary_key: v} for v in self.vary_values] if self.vary_key else [{}]
        )
        specs: list[RunSpec] = []

        def add(study: str, parameters: dict[str, Any], label: list[str]) -> None:
            run_id = "__".join([study, *label]).replace("/", "_").replace(" ", "")
            path = str(self.vehicle_path)
            specs.append(RunSpec(study, run_id, parameters, path, digest, code, vehicle_text, release))

        for loading in loadings:
            load_label = [f"{k}={_label_number(v)}" for k, v in loading.items()]
            study = self.studies.get("predict")
            if study is not None:
                add("predict", {"loading": loading, **study}, load_label)
            study = self.studies.get("simulate")
            if study is not None:
                # A speed relative to V_c is resolved when the run executes (V_c of its loading at
                # order 3, in the [predict] speed range): "V=Vc-2" in the run identifier.
                speeds = [(f"V={_label_number(v)}", {"speed_mps": v}) for v in study["speeds_mps"]]
                critical_range = list((self.studies.get("predict") or {}).get("speed_range_mps") or [])
                speeds += [
                    (
                        f"V=Vc{format(offset, '+.10g')}",
                        {
                            "speed_relative_to_critical_mps": offset,
                            "critical_speed_range_mps": critical_range or list(PREDICT_SPEED_RANGE_MPS),
                        },
                    )
                    for offset in study["speeds_relative_to_critical_mps"]
                ]
                for engine in study["engines"]:
                    for speed_label, speed in speeds:
                        for k, disturbance in enumerate(study["disturbances"]):
                            parameters = {
                                "loading": loading,
                                "engine": engine,
                                **speed,
                                "disturbance": disturbance,
                                "duration_s": study["duration_s"],
                                "budget_s": study["budget_s"],
                            }
                            add("simulate", parameters, [*load_label, engine, speed_label, f"d{k}"])
            study = self.studies.get("onset")
            if study is not None:
                for engine in study["engines"]:
                    parameters = {
                        "loading": loading,
                        "engine": engine,
                        "kick": study["kick"],
                        "duration_s": study["duration_s"],
                        "budget_s": study["budget_s"],
                    }
                    add("onset", parameters, [*load_label, engine])
            study = self.studies.get("fig5")
            if study is not None:
                for engine in study["engines"]:
                    for lam in study["lambdas_mps"]:
                        parameters = {
                            "loading": loading,
                            "engine": engine,
                            "lambda_mps": lam,
                            "duration_s": study["duration_s"],
                            "budget_s": study["budget_s"],
                        }
                        add("fig5", parameters, [*load_label, engine, f"lambda={_label_number(lam)}"])
            study = self.studies.get("cycles")
            if study is not None:
                add("cycles", {"loading": loading, **study}, load_label)
            study = self.studies.get("lateral")
            if study is not None:
                speeds = study["speeds_mps"]
                curve = [0.75 * min(speeds), 1.25 * max(speeds)]
                for speed in speeds:
                    parameters = {"loading": loading, **study, "speed_mps": speed, "curve_range_mps": curve}
                    del parameters["speeds_mps"]
                    add("lateral", parameters, [*load_label, f"V={_label_number(speed)}"])
        study = self.studies.get("generalized_hopf")
        if study is not None and self.vary_key:
            parameters = {"loading": {}, "key": self.vary_key, "values": list(self.vary_values), **study}
            add("generalized_hopf", parameters, [])
        return specs


NAME_MAX_CHARACTERS = 100
"""A scenario name becomes file names (``<name>.rrd``, ``reports/<name>``): kept well below the
255-byte limit of common file systems, with room for suffixes."""


def _file_name_rule(name: str) -> str | None:
    """Why ``name`` cannot be a plain file name, or None: no folder, no escape, no control bytes."""
    if len(name) > NAME_MAX_CHARACTERS:
        return f"must be at most {NAME_MAX_CHARACTERS} characters (it names files), not {len(name)}"
    if any(ord(c) < 32 or ord(c) == 127 for c in name):
        return "must be a plain file name: no NUL or other control characters"
    if "/" in name or "\\" in name:
        return "must be a plain file name: no path separators (/ or \\)"
    if ".." in name or name.strip() in ("", "."):
        return 'must be a plain file name: not ".", and no ".."'
    return None


def _label_number(value: float) -> str:
    """A number in a run identifier: short, and distinct for values that differ (10 digits)."""
    return format(value, ".10g")


def _number_list(reader: TableReader, name: str, *, above: float | None = None) -> list[float] | None:
    values = reader.array(name, optional=True)
    if values is None:
        return None
    if not values:
        reader.report(name, values, "must be a non-empty array of numbers")
        return None
    out = []
    for k, value in enumerate(values):
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            reader.report(f"{name}[{k}]", value, "must be a finite number")
            return None
        if above is not None and not value > above:
            reader.report(f"{name}[{k}]", value, f"must be > {above:g}")
            return None
        if float(value) in out:
            first = f"{reader.key(name)}[{out.index(float(value))}]"
            reader.report(f"{name}[{k}]", value, f"repeats {first}; each value once")
            return None
        out.append(float(value))
    return out


def _range(reader: TableReader, name: str, *, above: float | None = None) -> list[float] | None:
    """``{ start, stop, count }`` -> count values from start to stop inclusive."""
    table = reader.table(name, optional=True)
    if table is None:
        return None
    start = table.number("start", above=above)
    stop = table.number("stop", above=above)
    count = table.integer("count")
    table.finish()
    if count is not None and count < 1:
        table.report("count", count, "must be >= 1")
        return None
    if None in (start, stop, count):
        return None
    if count > 1 and start == stop:
        table.report("count", count, "must be 1 when start equals stop (the values would repeat)")
        return None
    if count == 1:
        return [start]
    return [start + (stop - start) * k / (count - 1) for k in range(count)]


def _list_or_range(reader: TableReader, list_name: str, range_name: str, *, above=None, required=True):
    if reader.has(list_name) and reader.has(range_name):
        reader.report(
            range_name, reader.raw(range_name), f"give either {list_name} or {range_name}, not both"
        )
    values = _number_list(reader, list_name, above=above)
    if values is None:
        values = _range(reader, range_name, above=above)
    if values is None and required and not (reader.has(list_name) or reader.has(range_name)):
        reader.report(
            list_name,
            "(missing)",
            f"required: {list_name} = [...] or {range_name} = {{ start, stop, count }}",
        )
    return values


def _engines(reader: TableReader) -> list[str] | None:
    raw = reader.array("engines")
    if raw is None:
        return None
    if not raw or not all(isinstance(e, str) for e in raw):
        reader.report("engines", raw, "must be a non-empty array of engine names")
        return None
    valid = engine_names()
    for k, engine in enumerate(raw):
        if engine not in valid:
            reader.report(f"engines[{k}]", engine, f"unknown engine; valid: {', '.join(valid)}")
            return None
    if len(set(raw)) != len(raw):
        reader.report("engines", raw, "lists an engine twice")
        return None
    return list(raw)


def _disturbances(reader: TableReader) -> list[dict[str, float]] | None:
    if not reader.has("disturbances"):
        reader.array("disturbances", optional=True)
        return [{"dphi_1": 0.01}]
    raw = reader.array("disturbances")
    if raw is None:
        return None
    if not raw:
        reader.report("disturbances", raw, "must be a non-empty array of tables like { phi_1 = 0.01 }")
        return None
    out, valid_list = [], True
    for k, table in enumerate(raw):
        if not isinstance(table, dict) or not table:
            reader.report(f"disturbances[{k}]", table, "must be a table like { phi_1 = 0.01 }")
            valid_list = False
            continue
        for state, value in table.items():
            valid = state in STATE_NAMES_FIXED or any(
                state.startswith(p) and state[len(p) :].isdigit() and int(state[len(p) :]) >= 1
                for p in STATE_PREFIXES
            )
            if not valid:
                reader.report(
                    f"disturbances[{k}].{state}", value, "unknown state; valid: phi_i, dphi_i (i >= 1), v, r"
                )
                valid_list = False
            elif isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                reader.report(f"disturbances[{k}].{state}", value, "must be a finite number")
                valid_list = False
        out.append({s: v for s, v in table.items()})
    # Every entry is checked (each problem reported); the list is usable only if all are valid.
    return [{s: float(v) for s, v in d.items()} for d in out] if valid_list else None


def _read_study(name: str, reader: TableReader) -> tuple[dict[str, Any], bool]:
    """The study's settings (None where a key was invalid) and whether all of them were valid."""
    problems_before = reader.problem_count
    study: dict[str, Any] = {}
    if name == "predict":
        orders = reader.array("orders", optional=True)
        orders = [3, 5] if orders is None and not reader.has("orders") else orders or []
        if not orders or any(isinstance(o, bool) or o not in (3, 5) for o in orders):
            reader.report(
                "orders", reader.raw("orders"), "must be a non-empty array of truncation orders 3 and/or 5"
            )
        study["orders"] = sorted(set(orders))
        speed_range = _number_list(reader, "speed_range_mps", above=0.0)
        if speed_range is not None and (len(speed_range) != 2 or not speed_range[0] < speed_range[1]):
            reader.report("speed_range_mps", speed_range, "must be [low, high] with low < high")
        study["speed_range_mps"] = speed_range or list(PREDICT_SPEED_RANGE_MPS)
    elif name == "simulate":
        study["engines"] = _engines(reader)
        # Fixed speeds, speeds relative to each loading's V_c, or both (each list runs).
        relative = _number_list(reader, "speeds_relative_to_critical_mps")
        # + 0.0: -0.0 is 0 (run id "V=Vc+0", never "V=Vc-0").
        study["speeds_relative_to_critical_mps"] = [float(v) + 0.0 for v in relative or []]
        study["speeds_mps"] = (
            _list_or_range(reader, "speeds_mps", "speed_range", above=0.0, required=False) or []
        )
        if not any(reader.has(k) for k in ("speeds_mps", "speed_range", "speeds_relative_to_critical_mps")):
            reader.report(
                "speeds_mps",
                "(missing)",
                "required: speeds_mps = [...], speed_range = { start, stop, count }, or "
                "speeds_relative_to_critical_mps = [...] (V - V_c of each loading; combines with either)",
            )
        study["disturbances"] = _disturbances(reader)
        # The default kick is the first rate state the vehicle has (r on a single unit): resolved
        # in _check_vehicle, where the vehicle is known.
        study["default_disturbance"] = not reader.has("disturbances")
        study["duration_s"] = reader.number("duration_s", optional=True, above=0.0) or 60.0
        study["budget_s"] = reader.number("budget_s", optional=True, above=0.0) or 300.0
    elif name == "onset":
        study["engines"] = _engines(reader)
        kick = reader.number("kick", optional=True, above=0.0, why="a kick of the first rate state [rad/s]")
        if kick is not None and kick > 1.0:
            reader.report("kick", kick, "must be at most 1 rad/s (a small disturbance)")
        study["kick"] = kick or 1e-4
        low, high = ONSET_DURATION_RANGE_S
        duration = reader.number("duration_s", optional=True, above=low, why="the first 10 s are a transient")
        if duration is not None and duration > high:
            reader.report("duration_s", duration, f"must be at most {high:g} s (an hour simulated)")
        study["duration_s"] = duration  # None: chosen from the critical mode (60 s, or 8 periods)
        study["budget_s"] = reader.number("budget_s", optional=True, above=0.0) or ONSET_BUDGET_S
    elif name == "fig5":
        study["engines"] = _engines(reader)
        lambdas = _number_list(reader, "lambdas_mps")
        if lambdas is None and not reader.has("lambdas_mps"):
            lambdas = [-2.0]
        for k, lam in enumerate(lambdas or []):
            if not lam < 0:
                reader.report(f"lambdas_mps[{k}]", lam, "must be < 0 (the stable side of V_c)")
        study["lambdas_mps"] = lambdas
        study["duration_s"] = (
            reader.number(
                "duration_s",
                optional=True,
                above=20.0,
                why="peaks in the first 5 s are ignored and a run must leave the cycle's neighbourhood",
            )
            or 120.0
        )
        if study["duration_s"] > 3600.0:
            reader.report("duration_s", study["duration_s"], "must be at most 3600 s (an hour simulated)")
        study["budget_s"] = reader.number("budget_s", optional=True, above=0.0) or FIG5_BUDGET_S
    elif name == "generalized_hopf":
        study["start"] = reader.number("start", optional=True)
        auto = reader.boolean("auto", optional=True)
        study["auto"] = True if auto is None else auto
    elif name == "lateral":
        engines = reader.array("engines", optional=True)
        if engines is None and not reader.has("engines"):
            engines = list(LATERAL_ENGINES)
        if not engines or any(e not in LATERAL_ENGINES for e in engines) or len(set(engines)) != len(engines):
            reader.report(
                "engines",
                reader.raw("engines"),
                "must be a non-empty array of distinct engines with a steer input: "
                + ", ".join(LATERAL_ENGINES),
            )
        study["engines"] = list(engines or [])
        speeds = _list_or_range(reader, "speeds_mps", "speed_range", above=0.0, required=False)
        study["speeds_mps"] = speeds or list(LATERAL_SPEEDS_MPS)
        for k, speed in enumerate(study["speeds_mps"]):
            if speed > LATERAL_MAX_SPEED_MPS:
                reader.report(
                    f"speeds_mps[{k}]",
                    speed,
                    f"must be at most {LATERAL_MAX_SPEED_MPS:g} m/s (far beyond any road vehicle)",
                )
        scale = reader.number("amplitude_scale", optional=True, above=0.0, why="it scales the manoeuvres")
        if scale is not None and scale > 2.0:
            reader.report("amplitude_scale", scale, "must be at most 2 (0.3 g at the steered axle)")
        study["amplitude_scale"] = scale or 1.0
        speed_range = _number_list(reader, "speed_range_mps", above=0.0)
        if speed_range is not None and (len(speed_range) != 2 or not speed_range[0] < speed_range[1]):
            reader.report("speed_range_mps", speed_range, "must be [low, high] with low < high")
        study["speed_range_mps"] = speed_range or list(LATERAL_SPEED_RANGE_MPS)
        study["budget_s"] = reader.number("budget_s", optional=True, above=0.0) or 600.0
    elif name == "cycles":
        speed_range = _number_list(reader, "speed_range_mps", above=0.0)
        if speed_range is not None and (len(speed_range) != 2 or not speed_range[0] < speed_range[1]):
            reader.report("speed_range_mps", speed_range, "must be [low, high] with low < high")
        study["speed_range_mps"] = speed_range
    reader.finish()
    return study, reader.problem_count == problems_before


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario file; every problem is raised at once (InputFileError)."""
    path = Path(path)
    document = read_toml_file(path)
    problems: list[Problem] = []
    top = TableReader(document, "", problems)
    name = top.string("name", optional=True)
    if name is not None:
        rule = _file_name_rule(name)
        if rule:
            top.report("name", name, rule)
    name = name or path.stem
    description = top.string("description", optional=True, free_text=True) or ""
    vehicle_text = top.string("vehicle")
    vehicle_path = None
    if vehicle_text is not None:
        vehicle_path = (path.parent / vehicle_text).resolve()
        if not vehicle_path.is_file():
            top.report("vehicle", vehicle_text, f"no such file (looked for {vehicle_path})")
            vehicle_path = None
    vary_key, vary_values, vary_label, vary_offset, vary_scale, vary_unit = None, (), None, 0.0, 1.0, None
    vary = top.table("vary", optional=True)
    if vary is not None:
        vary_key = vary.string("key")
        values = _list_or_range(vary, "values", "range")
        vary_label = vary.string("label", optional=True)
        vary_offset = vary.number("offset", optional=True) or 0.0
        # Display only (tables, plots, entity paths): shown value = (value + offset) * scale, unit.
        vary_scale = vary.number("scale", optional=True)
        if vary_scale == 0:
            vary.report(
                "scale", vary.raw("scale"), "must be nonzero (shown value = (value + offset) * scale)"
            )
        vary_scale = vary_scale or 1.0
        vary_unit = vary.string("unit", optional=True, allow_empty=True)
        vary.finish()
        vary_values = tuple(values or ())
    studies, partial = {}, {}
    for study in STUDIES:
        reader = top.table(study, optional=True)
        if reader is not None:
            parsed, valid = _read_study(study, reader)
            partial[study] = parsed
            if valid:
                studies[study] = parsed
    outputs_reader = top.table("outputs", optional=True)
    outputs = {"recording": True, "report": True}
    if outputs_reader is not None:
        for key in list(outputs):
            value = outputs_reader.boolean(key, optional=True)
            if value is not None:
                outputs[key] = value
        outputs_reader.finish()
    top.finish()
    if not problems and not studies:
        problems.append(
            Problem("(document)", "(no study)", f"name at least one study table: {', '.join(STUDIES)}")
        )
    if "generalized_hopf" in partial and vary_key is None:
        problems.append(
            Problem(
                "generalized_hopf", "(table)", "needs a [vary] table: the loading key and range to search"
            )
        )
    elif "generalized_hopf" in partial and vary_values:
        start = partial["generalized_hopf"].get("start")
        if len(vary_values) < 2:
            problems.append(
                Problem("vary", f"{len(vary_values)} value", "generalized_hopf needs two values or more")
            )
        elif start is not None and not min(vary_values) <= start <= max(vary_values):
            problems.append(
                Problem(
                    "generalized_hopf.start",
                    format(start, "g"),
                    f"must lie in the [vary] range {min(vary_values):g} to {max(vary_values):g}",
                )
            )
    if vehicle_path is not None:
        _check_vehicle(vehicle_path, partial, problems)
    vehicle_valid = vehicle_path is not None and not any(p.key == "vehicle" for p in problems)
    if vehicle_valid and vary_key is not None:
        _check_vary(path, vehicle_path, vary_key, vary_values, problems)
    scenario = Scenario(
        name,
        description,
        path.resolve(),
        vehicle_path,
        vary_key,
        vary_values,
        studies,
        outputs,
        vary_label,
        vary_offset,
        vary_scale,
        vary_unit,
    )
    if not problems:
        ids = [r.run_id for r in scenario.runs()]
        for run_id in sorted({i for i in ids if ids.count(i) > 1}):
            problems.append(
                Problem(
                    "(runs)", run_id, "two runs share this identifier: values equal to 10 digits; spread them"
                )
            )
    if problems:
        raise InputFileError(str(path), problems)
    return scenario


def _check_vehicle(vehicle_path: Path, studies: dict, problems: list[Problem]) -> None:
    """The vehicle file must be valid, and the disturbances must name states it has."""
    from ._vehicle_file import load_vehicle

    try:
        vehicle = load_vehicle(vehicle_path)
    except InputFileError as error:
        for p in error.problems:
            problems.append(Problem("vehicle", f"{error.source}: {p.key}: {p.value}", p.rule))
        return
    n_articulations = len(vehicle.units) - 1
    simulate = studies.get("simulate", {})
    if n_articulations == 0 and simulate.get("default_disturbance"):
        simulate["disturbances"] = [{"r": 0.01}]
    for k, disturbance in enumerate(simulate.get("disturbances") or []):
        for state in disturbance:
            index = state.removeprefix("d").removeprefix("phi_")
            if state.startswith(STATE_PREFIXES) and not 1 <= int(index) <= n_articulations:
                problems.append(
                    Problem(
                        f"simulate.disturbances[{k}].{state}",
                        format(disturbance[state], "g"),
                        f"{vehicle.name} is a single unit: no articulation angles (its states are v, r)"
                        if n_articulations == 0
                        else f"{vehicle.name} has articulation angles "
                        + ("phi_1 only" if n_articulations == 1 else f"phi_1..phi_{n_articulations} only"),
                    )
                )


def _check_vary(path: Path, vehicle_path: Path, key: str, values, problems: list[Problem]) -> None:
    """Every loading value must give a valid vehicle (checked now, so that nothing runs if not)."""
    from ._vehicle_file import load_vehicle

    for value in values:
        try:
            load_vehicle(vehicle_path, overrides={key: value})
        except InputFileError as error:
            for p in error.problems:
                problems.append(
                    Problem(f"vary ({key} = {value:g})", f"{error.source}: {p.key}: {p.value}", p.rule)
                )
        except InvalidInputError as error:
            problems.append(Problem("vary.key", f'"{key}"', str(error)))
            return
