"""Verdicts: one record per cross-check of a batch or of the CI gate, its tolerance and why.

A :class:`Verdict` says what was compared (``check``, ``case``), ``measured`` against
``reference`` (in ``unit``), their ``difference`` (relative; ``difference_of`` says of what),
the ``tolerance`` and ``tolerance_why``, ``passed`` (None: skipped, ``note`` says why) and a
``note`` on validity. ``gate``: whether ``combistab check`` fails (exit 3) when it fails. Two
kinds of check:

- **precision checks** (gated): both sides solve the same equations, so they must agree to the
  precision the comparison can reach: AUTO's Hopf speed and every engine's onset vs the predicted
  V_c (the gate's tolerances, :data:`AUTO_RELATIVE_TOLERANCE`, :data:`ONSET_RELATIVE_TOLERANCE`),
  a Fig. 5 threshold vs the shooting cycle, and the full engines' simulated histories vs native;
- **findings** (not gated): the truncated theory against the full equations (normal-form
  amplitudes and the order-5 fold vs AUTO-07p, the truncated engines vs native). The truncated
  form is only asymptotically right (exact as the amplitude goes to 0), so no precision bound
  exists; :data:`THEORY_RELATIVE_TOLERANCE` marks where it stops being useful. A miss is a
  result about the theory (where it stops holding), not an error: the batch still exits 0.

A batch's verdicts come from its stored runs (:mod:`._batch_verdicts`), the gate's from its checks
(:func:`._check.check_verdicts`). Here: the tolerances with their reasons, the record, and its
outputs: ``verdicts.json`` (:func:`write_verdicts`), a text table (:func:`verdict_lines`) and JUnit
XML (:func:`junit_xml`, one test case per verdict). Each record carries its run's ``loading``
overrides and a readable ``case`` (with the scenario's ``[vary]`` label when it has one), so that
tables can show either.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Iterable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from combistab.engines import ContinuationSettings

from ._json_output import json_text, write_text_atomic

# -- tolerances, each with why ---------------------------------------------------------------------

AUTO_RELATIVE_TOLERANCE = ContinuationSettings().special_point_tolerance
"""Bound on |AUTO's Hopf speed - V_c| / V_c: AUTO's own tolerance for locating it (EPSS)."""
AUTO_WHY = (
    "AUTO-07p's EPSS, the tolerance it locates a special point to: both sides solve the same linear "
    "eigenvalue problem of the same equations (measured 1.1e-10 and 1.5e-9 on the bundled vehicles)"
)

ONSET_RELATIVE_TOLERANCE = 1e-5
"""Bound on (|onset - V_c| + the onset's uncertainty) / V_c."""
ONSET_WHY = (
    "the whole error bar |onset - V_c| + uncertainty within 1e-5 of V_c: 4x the worst measured bar "
    "(2.2e-6, Exudyn on the A-triple, whose numerical damping biases the growth rate), while an "
    "onset 1e-4 off fails by 10x"
)

FIG5_WHY = (
    "the bisection bracket's relative width plus a^2 (a = the cycle's largest articulation amplitude "
    "in rad): the start ray is the linear eigenvector, not the cycle's own shape, which departs from "
    "it by O(a^2) relative (measured +8.0e-4 at a = 0.16 rad on the tractor-semitrailer)"
)

ENGINE_STEP_S = {"exudyn": 5e-3, "mujoco": 1e-2}
"""The full engines' default steps h [s] (``step_s`` of engines/_exudyn.py and _mujoco.py; a test
checks they still match): a batch runs the engines at their defaults."""

ENGINE_ERROR_SAFETY = 3.0
"""The bound is this many times the error model. The model is the leading term for a linear
oscillation: measured 0.2 to 1.0 of it on runs inside the model's range, up to 1.6 (Exudyn) and
3 (MuJoCo, under the floor) on runs that grow past it, where the motion is no longer one linear
mode (A-triple, d3 = 0.5 and 1.25 m at V_c + 1.5 m/s); see :func:`engine_tolerance`."""

ENGINE_ERROR_FLOOR = 1e-6
"""Added to every engine pair's bound: native's own global error (DOP853 at rtol 1e-10 over some
1e4 steps, at most ~1e-6 of the amplitude), which no engine can agree to better than."""


def phase_error_per_radian(engine: str, omega_rad_s: float) -> float:
    """The leading-order phase error [rad per rad of phase] of ``engine``'s integrator on an
    oscillation at ``omega_rad_s`` (0 for native, whose error is in :data:`ENGINE_ERROR_FLOOR`).

    Each engine's integrator has its own error model, so each pair has its own bound (one bound
    set from the tractor-semitrailer's oscillation was too tight for Exudyn on long chains, whose
    critical mode is faster, and some 500 times too loose for MuJoCo):

    - exudyn: generalized-alpha at constant h is second order; its error is a phase error
      (omega h)^2 / 12 per radian (engines/_exudyn.py, point 5);
    - mujoco: classical RK4 at constant h, phase error (omega h)^4 / 120 per radian (the z^5 / 120
      term of its amplification factor at z = i omega h; its amplitude error is higher order).
    """
    h = ENGINE_STEP_S.get(engine)
    if engine == "exudyn":
        return (omega_rad_s * h) ** 2 / 12
    if engine == "mujoco":
        return (omega_rad_s * h) ** 4 / 120
    return 0.0


def engine_tolerance(engine: str, reference: str, omega_rad_s: float, span_s: float) -> tuple[float, str]:
    """Bound on max_t |y - y_ref| / max_t |y_ref| of ``engine`` vs ``reference`` over ``span_s`` [s]
    of an oscillation at ``omega_rad_s``, and why: a phase error e (rad per rad) shifts a sinusoid
    by e omega T after time T, which moves it by at most that share of its amplitude.

    ``omega_rad_s``: the reference run's mean frequency, or its RMS rate where larger (a decay).
    Measured over 60 s (difference / model): exudyn vs native 3.6e-4 on the tractor-semitrailer at
    24 m/s (0.6); on the A-triple at V_c -+ 1 and 1.5 m/s of its four loadings (omega 2.0 to
    3.0 rad/s) 1.9e-4 to 3.3e-3 (0.1 to 1.6, the most on runs growing past the model's range);
    mujoco vs native 5.5e-8 (0.8) and 3.7e-8 to 9.3e-7 (0.1 to 3: under the floor). The model's
    coefficient 1/12 is the trapezoidal rule's; Exudyn's generalized-alpha at rho_inf = 0.8 has
    0.088 (its amplification matrix on x'' = -omega^2 x), within the safety factor.
    """
    phase = phase_error_per_radian(engine, omega_rad_s) + phase_error_per_radian(reference, omega_rad_s)
    tolerance = float(ENGINE_ERROR_SAFETY * phase * omega_rad_s * span_s + ENGINE_ERROR_FLOOR)
    models = {
        "exudyn": "generalized-alpha's phase error (omega h)^2/12 per radian, h = 5 ms",
        "mujoco": "RK4's phase error (omega h)^4/120 per radian, h = 10 ms",
    }
    parts = [models[e] for e in (engine, reference) if e in models] or ["no integrator error model"]
    why = (
        f"{engine} vs {reference}: {ENGINE_ERROR_SAFETY:g} x (" + " + ".join(parts) + ") x the phase "
        f"omega T the run covers (omega its mean frequency, or RMS rate if larger; T its length), "
        f"+ {ENGINE_ERROR_FLOOR:.0e} "
        "(native's own error): each integrator's known error model, so each engine pair its own bound"
    )
    return tolerance, why


THEORY_RELATIVE_TOLERANCE = 0.05
"""Bound on |truncated theory / full equations - 1| that marks where the theory stops being useful."""
LATERAL_RELATIVE_TOLERANCE = 1e-3
"""Bound on the relative difference of a lateral measure between two engines (issue 13's goal)."""

LATERAL_WHY = (
    "issue 13's goal for the measured yaw damping, rearward amplification and offtracking: the "
    "engines run the same steer table, so they differ only by their integrators' errors (measured "
    "<= 8e-5 on the PBS A-double, Exudyn's generalized-alpha at 5 ms; MuJoCo vs native 1.5e-7)"
)

THEORY_WHY = (
    "not a precision bound: the truncated form is only asymptotically right (exact as the amplitude "
    "goes to 0, its error growing with |V - V_c| and the amplitude); 5 % marks where it stops being "
    "useful for an assessment: a miss is a finding about the theory, not an error"
)

# -- the record ------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Verdict:
    """One cross-check (module docstring); ``passed`` None: skipped (``note`` says why)."""

    check: str
    kind: str
    case: str
    measured: float | None = None
    reference: float | None = None
    unit: str = ""
    difference: float | None = None
    difference_of: str = ""
    tolerance: float | None = None
    tolerance_why: str = ""
    passed: bool | None = None
    gate: bool = True
    note: str = ""
    loading: dict = field(default_factory=dict)
    engine: str | None = None

    @property
    def failed(self) -> bool:
        return self.passed is False

    @property
    def title(self) -> str:
        """ "check: case" (the check alone for a batch without loadings)."""
        return f"{self.check}: {self.case}" if self.case else self.check

    def document(self) -> dict[str, Any]:
        """The JSON record (``pass`` for ``passed``)."""
        document = asdict(self)
        document["pass"] = document.pop("passed")
        return document

    @classmethod
    def from_document(cls, document: dict[str, Any]) -> Verdict:
        fields = dict(document)
        fields["passed"] = fields.pop("pass")
        return cls(**fields)


def relative(measured: float | None, reference: float | None) -> float | None:
    """measured / reference - 1, None where either is missing or the reference is 0."""
    if measured is None or reference is None or reference == 0:
        return None
    return measured / reference - 1


def onset_verdict(
    check: str,
    onset: float,
    uncertainty: float,
    critical: float,
    *,
    samples: int,
    tolerance: float = ONSET_RELATIVE_TOLERANCE,
    **fields,
) -> Verdict:
    """An engine's onset speed [m/s] +- ``uncertainty`` vs V_c: passes when the whole error bar,
    |onset - V_c| + uncertainty, is within ``tolerance`` V_c; ``fields``: case, loading, engine."""
    note = f"+- {uncertainty:.1e} m/s (counted against the tolerance), {samples} runs"
    if uncertainty > tolerance * critical:
        note += "; the onset is not resolved to the tolerance"
    return Verdict(
        check=check,
        kind="onset",
        measured=onset,
        reference=critical,
        unit="m/s",
        difference=relative(onset, critical),
        difference_of="onset / V_c - 1",
        tolerance=tolerance,
        tolerance_why=ONSET_WHY,
        passed=abs(onset - critical) + uncertainty <= tolerance * critical,
        note=note,
        **fields,
    )


# -- outputs ---------------------------------------------------------------------------------------


def summary(verdicts: Iterable[Verdict]) -> dict[str, Any]:
    """Counts (passed, failed, skipped), the failed gated and ungated checks' cases."""
    verdicts = list(verdicts)
    return {
        "total": len(verdicts),
        "passed": sum(v.passed is True for v in verdicts),
        "failed": sum(v.failed for v in verdicts),
        "skipped": sum(v.passed is None for v in verdicts),
        "gate_failed": [v.title for v in verdicts if v.failed and v.gate],
        "findings": [v.title for v in verdicts if v.failed and not v.gate],
    }


def verdicts_document(verdicts: Sequence[Verdict], *, name: str) -> dict[str, Any]:
    return {"scenario": name, "summary": summary(verdicts), "verdicts": [v.document() for v in verdicts]}


def write_verdicts(out_dir: str | Path, verdicts: Sequence[Verdict], *, name: str) -> Path:
    """``out_dir/verdicts.json`` ({"scenario", "summary", "verdicts": [...]}), written atomically."""
    path = Path(out_dir) / "verdicts.json"
    write_text_atomic(path, json_text(verdicts_document(verdicts, name=name), indent=1))
    return path


def gate_failed(verdicts: Iterable[Verdict]) -> bool:
    """Whether a gated verdict failed (``combistab check`` exits 3)."""
    return any(v.failed and v.gate for v in verdicts)


def _number(value: float | None, spec: str) -> str:
    return "-" if value is None else format(value, spec)


def verdict_cells(v: Verdict) -> list[str]:
    """(check, case, measured, reference, difference, tolerance, result, note) as text cells."""
    spec = ".6f" if v.unit in ("m/s", "rad", "rad/s") else ".6g"
    result = {True: "pass", False: "FAIL" if v.gate else "FAIL (finding)", None: "skipped"}[v.passed]
    return [
        v.check,
        v.case or "-",
        _number(v.measured, spec) + (f" {v.unit}" if v.measured is not None else ""),
        _number(v.reference, spec) + (f" {v.unit}" if v.reference is not None else ""),
        _number(v.difference, "+.2e"),
        _number(v.tolerance, ".1e"),
        result,
        v.note,
    ]


def verdict_lines(verdicts: Sequence[Verdict], title: str) -> list[str]:
    """A plain-text table of the verdicts, then the gate's verdict line."""
    rows = [["check", "case", "measured", "reference", "difference", "tolerance", "result", "note"]]
    rows += [verdict_cells(v) for v in verdicts]
    widths = [max(len(r[k]) for r in rows) for k in range(7)]
    lines = [title] + [
        "  " + "  ".join(c.ljust(w) for c, w in zip(r, widths, strict=False)) + "  " + r[7] for r in rows
    ]
    s = summary(verdicts)
    lines.append(
        f"{s['passed']} passed, {s['failed']} failed ({len(s['findings'])} findings, not gated), "
        f"{s['skipped']} skipped"
    )
    lines.append("FAILED: " + "; ".join(s["gate_failed"]) if s["gate_failed"] else "gate passed")
    return lines


def junit_xml(verdicts: Sequence[Verdict], *, suite: str) -> str:
    """The verdicts as JUnit XML: one ``testcase`` per verdict (name "check: case"), a gated
    failure as ``<failure type="gate">``, a finding as ``<failure type="finding">`` (shown, but
    ``check`` still exits 0 for it), a skipped verdict as ``<skipped>``; measured, reference,
    difference, tolerance and its reason and the note in the failure's text, else in
    ``system-out``."""
    s = summary(verdicts)
    root = ET.Element("testsuites", name="combistab", tests=str(s["total"]), failures=str(s["failed"]))
    element = ET.SubElement(
        root,
        "testsuite",
        name=suite,
        tests=str(s["total"]),
        failures=str(s["failed"]),
        skipped=str(s["skipped"]),
        errors="0",
    )
    for v in verdicts:
        case = ET.SubElement(
            element,
            "testcase",
            classname=f"combistab.{'gate' if v.gate else 'finding'}.{v.kind}",
            name=v.title,
            time="0",
        )
        check, _, measured, reference, difference, tolerance, _, _ = verdict_cells(v)
        details = (
            f"measured {measured}, reference {reference}, difference {difference} ({v.difference_of}), "
            f"tolerance {tolerance} ({v.tolerance_why or 'none'})\n{v.note}"
        )
        if v.failed:  # the details once: in the failure, else as the case's output
            kind = "gate" if v.gate else "finding"
            failure = ET.SubElement(case, "failure", type=kind, message=f"{kind}: {v.note or check}")
            failure.text = details
            continue
        if v.passed is None:
            ET.SubElement(case, "skipped", message=v.note)
        ET.SubElement(case, "system-out").text = details
    ET.indent(root)
    return ET.tostring(root, encoding="unicode", xml_declaration=True) + "\n"


def write_junit(path: str | Path, verdicts: Sequence[Verdict], *, suite: str) -> Path:
    """Write :func:`junit_xml` to ``path`` atomically (its missing folders created)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    write_text_atomic(path, junit_xml(verdicts, suite=suite))
    return path
