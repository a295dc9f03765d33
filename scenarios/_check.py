"""The CI gate: predicted, continued (AUTO-07p) and simulated onset speeds must agree.

Checks, each with its tolerance and why:

- AUTO's Hopf speed vs the predicted V_c: 1e-6 relative (both solve the same linear eigenvalue
  problem of the same generated equations, AUTO by its own Newton/continuation; the issue's
  bound). Skipped, and said so, when AUTO-07p is not installed.
- Every engine's simulated onset speed vs V_c: 0.1 % relative (the issue's bound; the growth
  rate near V_c is d sigma / dV (V - V_c) ~ 0.03 1/m, so 0.1 % of V_c is 7e-4 1/s of growth
  rate, an order of magnitude above the engines' measured growth-rate errors of < 1e-4 1/s).
"""

from __future__ import annotations

from dataclasses import dataclass

ONSET_RELATIVE_TOLERANCE = 1e-3
AUTO_RELATIVE_TOLERANCE = 1e-6


@dataclass(frozen=True)
class Check:
    """One comparison: ``passed`` is None when it was skipped (``note`` says why)."""

    name: str
    value: float | None
    reference: float | None
    tolerance: float
    passed: bool | None
    note: str = ""

    @property
    def relative_difference(self) -> float | None:
        if self.value is None or self.reference is None:
            return None
        return (self.value - self.reference) / self.reference


def run_check(vehicle, *, engines: tuple[str, ...], with_auto: bool = True) -> list[Check]:
    """Every check for one vehicle (see the module docstring); a failing engine is a failed check."""
    from combistab.derive import predict
    from combistab.engines import make_engine, onset_speed

    prediction = predict(vehicle, order=3)
    critical = prediction.critical.speed_mps
    checks: list[Check] = []
    if critical is None:
        return [Check("predicted V_c", None, None, 0.0, False, "no critical speed in the searched range")]
    if with_auto:
        checks.append(_auto_check(vehicle, critical))
    for name in engines:
        try:
            onset = onset_speed(make_engine(name, vehicle), critical)
        except Exception as error:  # noqa: BLE001 - reported as a failed check
            checks.append(
                Check(
                    f"onset {name}",
                    None,
                    critical,
                    ONSET_RELATIVE_TOLERANCE,
                    False,
                    f"{type(error).__name__}: {error}",
                )
            )
            continue
        difference = abs(onset.onset_speed_mps - critical) / critical
        checks.append(
            Check(
                f"onset {name}",
                onset.onset_speed_mps,
                critical,
                ONSET_RELATIVE_TOLERANCE,
                difference < ONSET_RELATIVE_TOLERANCE,
                f"+- {onset.uncertainty_mps:.1e} m/s, {len(onset.samples)} runs",
            )
        )
    return checks


def _auto_check(vehicle, critical: float) -> Check:
    from combistab.engines import AutoNotInstalledError, continuation

    try:
        result = continuation(vehicle)
    except AutoNotInstalledError as error:
        return Check("AUTO Hopf", None, critical, AUTO_RELATIVE_TOLERANCE, None, f"skipped: {error}")
    except Exception as error:  # noqa: BLE001 - reported as a failed check
        return Check(
            "AUTO Hopf", None, critical, AUTO_RELATIVE_TOLERANCE, False, f"{type(error).__name__}: {error}"
        )
    if result.exit_status != 0:
        note = f"AUTO-07p exited with status {result.exit_status}"
        return Check("AUTO Hopf", None, critical, AUTO_RELATIVE_TOLERANCE, False, note)
    if not result.hopf_speeds_mps:
        return Check("AUTO Hopf", None, critical, AUTO_RELATIVE_TOLERANCE, False, "AUTO found no Hopf point")
    nearest = min(result.hopf_speeds_mps, key=lambda v: abs(v - critical))
    passed = abs(nearest - critical) / critical < AUTO_RELATIVE_TOLERANCE
    return Check("AUTO Hopf", nearest, critical, AUTO_RELATIVE_TOLERANCE, passed)


def check_lines(vehicle, checks: list[Check]) -> list[str]:
    """The gate's table: one row per check, then the verdict."""
    lines = [
        f"{vehicle.name}: onset-speed gate (reference: predicted V_c)",
        f"  {'check':16s} {'value [m/s]':>14s} {'V_c [m/s]':>12s} {'rel. diff':>10s} "
        f"{'tolerance':>10s}  result",
    ]
    for c in checks:
        value = f"{c.value:14.6f}" if c.value is not None else f"{'-':>14s}"
        reference = f"{c.reference:12.6f}" if c.reference is not None else f"{'-':>12s}"
        difference = f"{c.relative_difference:+10.1e}" if c.relative_difference is not None else f"{'-':>10s}"
        verdict = {True: "pass", False: "FAIL", None: "skipped"}[c.passed]
        note = f"  ({c.note})" if c.note else ""
        lines.append(f"  {c.name:16s} {value} {reference} {difference} {c.tolerance:10.0e}  {verdict}{note}")
    failed = [c.name for c in checks if c.passed is False]
    lines.append("FAILED: " + ", ".join(failed) if failed else "all checks passed")
    return lines
