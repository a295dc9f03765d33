"""A loading in words: how tables, plots and entity paths name one value of a sweep.

A scenario's ``[vary]`` table gives the key (``units[1].cm_x_m``) and, for display, a ``label``
(``"d1 [m] (semitrailer mass centre ahead of its axle)"``), an ``offset`` and a ``scale``, and a
``unit``. A run's loading ``{key: value}`` is shown as

    name = (value + offset) * scale unit        e.g. "d1 = 0.50 m"

where ``name`` is the label's text before its first " [" or " (" (the whole label if it has
neither; the key only when there is no label) and ``unit`` is the ``unit`` key, else what the
label has in brackets ("d1 [m]" -> "m"), else nothing. Values are shown with the fewest decimals
(2 to 6) that tell the sweep's values apart. :func:`loading_path_segment` is the same text without
spaces around "=" and without "/" or brackets (a rerun entity-path part: still to be escaped with
``rerun.escape_entity_path_part``, which escapes the space and "=").
"""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

MIN_DECIMALS, MAX_DECIMALS = 2, 6
"""Decimals of a displayed loading value: at least 2 ("0.50 m"), more only to tell values apart."""
EXACT_DECIMALS = 3
"""A value that has at most this many decimals is shown exactly (1.104 m, not 1.10 m)."""


@dataclass(frozen=True)
class SweepLabel:
    """How a sweep's loadings are displayed (the ``[vary]`` table's display keys).

    ``values`` are the sweep's raw values (the key's units): they only choose the decimals.
    """

    key: str | None = None
    label: str | None = None
    offset: float = 0.0
    scale: float = 1.0
    unit: str | None = None
    values: tuple[float, ...] = ()

    @classmethod
    def from_document(cls, vary: Mapping[str, Any] | None) -> SweepLabel:
        """From a batch's stored ``vary`` table (batch.json); missing keys take their defaults."""
        vary = vary or {}
        return cls(
            key=vary.get("key"),
            label=vary.get("label"),
            offset=float(vary.get("offset") or 0.0),
            scale=float(vary.get("scale") or 1.0),
            unit=vary.get("unit"),
            values=tuple(float(v) for v in vary.get("values") or ()),
        )

    def document(self) -> dict[str, Any]:
        """JSON-ready, read back by :meth:`from_document`."""
        return {
            "key": self.key,
            "label": self.label,
            "offset": self.offset,
            "scale": self.scale,
            "unit": self.unit,
            "values": list(self.values),
        }

    @property
    def name(self) -> str:
        """The short name: the label before " [" or " (", else the key ("loading" without one)."""
        if self.label:
            short = re.split(r"\s*[\[(]", self.label, maxsplit=1)[0].strip()
            return short or self.label.strip()
        return self.key or "loading"

    @property
    def display_unit(self) -> str:
        """The unit shown after a value: ``unit``, else the label's bracketed text, else ""."""
        if self.unit is not None:
            return self.unit
        found = re.search(r"\[([^\]]*)\]", self.label or "")
        return found.group(1).strip() if found else ""

    @property
    def axis_label(self) -> str:
        """A plot axis title: the full label (with the unit if the label does not name it)."""
        if not self.label:
            return self.key or "loading"
        unit = self.display_unit
        return self.label if not unit or f"[{unit}]" in self.label else f"{self.label} [{unit}]"

    def displayed(self, value: float) -> float:
        """The displayed number of a raw loading value: (value + offset) * scale."""
        return (value + self.offset) * self.scale

    def number(self, value: float) -> str:
        """The displayed value of a raw loading value, as text (no unit): with the sweep's
        decimals, or more (up to EXACT_DECIMALS) where they show the value exactly (1.104)."""
        shown = self.displayed(value)
        decimals = self._decimals()
        exact = next(
            (
                d
                for d in range(decimals, EXACT_DECIMALS + 1)
                if abs(round(shown, d) - shown) <= 1e-9 * max(abs(shown), 1.0)
            ),
            decimals,
        )
        return format(shown, f".{exact}f")

    def text(self, value: float) -> str:
        """ "d1 = 0.50 m" for a raw loading value."""
        unit = self.display_unit
        return f"{self.name} = {self.number(value)}" + (f" {unit}" if unit else "")

    def path_segment(self, value: float) -> str:
        """ "d1=0.50 m": :meth:`text` fit for an entity-path part (no "/", no brackets)."""
        unit = self.display_unit
        text = f"{self.name}={self.number(value)}" + (f" {unit}" if unit else "")
        return re.sub(r"\s*[/\\\[\](){}]\s*", "_", text).strip("_") or "loading"

    def _decimals(self) -> int:
        """The fewest decimals in MIN_DECIMALS..MAX_DECIMALS that tell the sweep's values apart."""
        shown = [self.displayed(v) for v in self.values]
        for decimals in range(MIN_DECIMALS, MAX_DECIMALS + 1):
            if len({format(v, f".{decimals}f") for v in shown}) == len(shown):
                return decimals
        return MAX_DECIMALS


def _parts(run: Any) -> tuple[Mapping[str, Any], Mapping[str, Any]]:
    """(parameters, document) of a stored run (``.parameters``), a stored record (a dict with
    ``parameters``) or a run's parameters (no document)."""
    if isinstance(run, Mapping) and isinstance(run.get("parameters"), Mapping):
        return run["parameters"], run.get("document") or {}
    return getattr(run, "parameters", run) or {}, getattr(run, "document", None) or {}


def _loading(run_or_parameters: Any) -> Mapping[str, float]:
    """The loading dict of a run or record, of its parameters, or the loading itself."""
    parameters = _parts(run_or_parameters)[0]
    if "loading" in parameters and isinstance(parameters["loading"], Mapping):
        return parameters["loading"]
    return parameters


def _sweep(sweep: SweepLabel | Mapping[str, Any] | None) -> SweepLabel:
    return sweep if isinstance(sweep, SweepLabel) else SweepLabel.from_document(sweep)


def loading_text(run_or_parameters: Any, sweep: SweepLabel | Mapping[str, Any] | None = None) -> str:
    """A run's loading in words, "d3 = 0.50 m" ("-" without a loading override).

    ``run_or_parameters``: a stored run (``.parameters``) or record (a dict with ``parameters``),
    a run's parameters, or its loading dict;
    ``sweep``: the batch's :class:`SweepLabel` (or its stored ``vary`` table). A loading of a key
    other than the sweep's shows as "key = value".
    """
    return _words(run_or_parameters, sweep, path=False)


def loading_path_segment(run_or_parameters: Any, sweep: SweepLabel | Mapping[str, Any] | None = None) -> str:
    """A run's loading as an entity-path part, "d3=0.50 m" ("bundled" without a loading override);
    no "/" and no brackets (escape it for rerun with ``rerun.escape_entity_path_part``)."""
    return _words(run_or_parameters, sweep, path=True)


def _words(run_or_parameters: Any, sweep, *, path: bool) -> str:
    loading = _loading(run_or_parameters)
    if not loading:
        return "bundled" if path else "-"
    label = _sweep(sweep)
    parts = []
    for key, value in loading.items():
        shown = label if key == label.key else SweepLabel(key=key, values=(value,))
        parts.append(shown.path_segment(value) if path else shown.text(value))
    return ("," if path else ", ").join(parts)


def sweep_values_text(values: Sequence[float], sweep: SweepLabel) -> str:
    """Several loadings of one sweep in words: "d1 = 0.50, 0.75 m"."""
    unit = sweep.display_unit
    return f"{sweep.name} = " + ", ".join(sweep.number(v) for v in values) + (f" {unit}" if unit else "")


def run_speed_mps(run: Any) -> float | None:
    """A simulate run's forward speed [m/s]: the one it ran at (its document's, for a run at
    V_c + offset, resolved when it ran), else its parameters'; None if it never ran."""
    parameters, document = _parts(run)
    speed = document.get("speed_mps")
    return speed if speed is not None else parameters.get("speed_mps")


def speed_text(run: Any) -> str:
    """A simulate run's speed in words: "V = 24 m/s", or "V = V_c + 2 = 24.35 m/s" for a run
    given relative to its loading's V_c ("V = V_c + 2" if it did not run)."""
    parameters = _parts(run)[0]
    speed = run_speed_mps(run)
    offset = parameters.get("speed_relative_to_critical_mps")
    if offset is None:
        return "V = -" if speed is None else f"V = {speed:g} m/s"
    absolute = "" if speed is None else f"{speed:.2f} m/s"
    relative = f"V = V_c {'-' if offset < 0 else '+'} {abs(offset):g}"
    return relative + (f" = {absolute}" if absolute else " m/s")
