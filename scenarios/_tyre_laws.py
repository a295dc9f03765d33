"""Per-tyre parameter laws of a vehicle file: cornering stiffness and friction versus load.

Each law is a frozen dataclass whose fields are exactly its keys in the file (so the schema and
the code cannot drift apart); ``field(metadata=...)`` holds each key's bound. Calling a law with
one tyre's static vertical load ``fz`` [N] gives that tyre's value.

    constant:  c(Fz) = value_N_per_rad
    quadratic: c(Fz) = c1_per_rad * Fz - c2_per_N_rad * Fz**2
    sine-atan: c(Fz) = a3_N_per_rad * sin(2 * atan(Fz / a4_N))
    friction:  mu(Fz) = mu0 - mu1_per_N * Fz
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import ClassVar, Protocol

_POSITIVE = {"above": 0.0}
_NON_NEGATIVE = {"at_least": 0.0}


class CorneringStiffnessLaw(Protocol):
    """Cornering stiffness of one tyre [N/rad] as a function of its load ``fz`` [N]."""

    law: ClassVar[str]

    def __call__(self, fz: float) -> float: ...


@dataclass(frozen=True)
class ConstantStiffness:
    """c(Fz) = value_N_per_rad."""

    law: ClassVar[str] = "constant"
    value_N_per_rad: float = field(metadata=_POSITIVE)

    def __call__(self, fz: float) -> float:
        return self.value_N_per_rad


@dataclass(frozen=True)
class QuadraticStiffness:
    """c(Fz) = c1_per_rad * Fz - c2_per_N_rad * Fz**2."""

    law: ClassVar[str] = "quadratic"
    c1_per_rad: float = field(metadata=_POSITIVE)
    c2_per_N_rad: float = field(metadata=_NON_NEGATIVE)

    def __call__(self, fz: float) -> float:
        return self.c1_per_rad * fz - self.c2_per_N_rad * fz**2


@dataclass(frozen=True)
class SineAtanStiffness:
    """c(Fz) = a3_N_per_rad * sin(2 * atan(Fz / a4_N)); peaks at a3 for Fz = a4."""

    law: ClassVar[str] = "sine-atan"
    a3_N_per_rad: float = field(metadata=_POSITIVE)
    a4_N: float = field(metadata=_POSITIVE)

    def __call__(self, fz: float) -> float:
        return self.a3_N_per_rad * math.sin(2.0 * math.atan(fz / self.a4_N))


STIFFNESS_LAWS: dict[str, type] = {
    law.law: law for law in (ConstantStiffness, QuadraticStiffness, SineAtanStiffness)
}


@dataclass(frozen=True)
class LinearFriction:
    """mu(Fz) = mu0 - mu1_per_N * Fz: friction level of one tyre, falling linearly with load."""

    mu0: float = field(metadata=_POSITIVE)
    mu1_per_N: float = field(metadata=_NON_NEGATIVE)

    def __call__(self, fz: float) -> float:
        return self.mu0 - self.mu1_per_N * fz


def law_keys(law_class: type) -> list[tuple[str, dict]]:
    """The file keys of a law class with their bounds, as ``(name, bound_kwargs)`` pairs."""
    return [(f.name, dict(f.metadata)) for f in fields(law_class)]
