"""What every iterative search (bisection, onset, shooting) shares: a wall-clock budget and its ends.

A search runs engine runs (or integrations) until it has its answer, and must end otherwise too,
with a status and a message instead of a hang:

- :class:`SearchTimeout` -- the search's wall-clock budget was spent (a result: status ``timeout``;
  raise the budget to search longer);
- :class:`EngineRunFailed` -- an engine run inside the search failed (its integrator gave up):
  the search has no answer, and its failure is never counted as an outcome (status ``failed``);
- :class:`SearchFailed` -- the search ended without an answer (no sign change, no cycle near the
  guess, too few peaks): the message says what was tried.

``KeyboardInterrupt`` is none of these: it passes through every search untouched.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field


class SearchFailed(RuntimeError):
    """The search ended without an answer; the message says what was tried and what to change."""


class EngineRunFailed(SearchFailed):
    """An engine run inside a search failed (status ``failed``): the search has no answer."""


class SearchTimeout(SearchFailed):
    """The search's wall-clock budget was spent before it had its answer."""


def check_budget(budget_s: float, *, name: str = "budget_s") -> float:
    """``budget_s`` [s] if it is a positive number (inf allowed: no budget), else ValueError."""
    if isinstance(budget_s, bool) or not isinstance(budget_s, int | float) or not budget_s > 0:
        raise ValueError(f"{name} must be a number > 0 s, got {budget_s!r}")
    return float(budget_s)


@dataclass
class Deadline:
    """A wall-clock budget [s] started at creation: ``remaining()`` and ``spent()``."""

    budget_s: float
    start: float = field(default_factory=time.perf_counter)

    def __post_init__(self):
        self.budget_s = check_budget(self.budget_s)

    def elapsed(self) -> float:
        return time.perf_counter() - self.start

    def remaining(self) -> float:
        return self.budget_s - self.elapsed() if math.isfinite(self.budget_s) else math.inf

    def spent(self) -> bool:
        return self.remaining() <= 0.0
