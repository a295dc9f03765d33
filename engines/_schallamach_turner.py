"""The Schallamach-Turner adhesion/sliding lateral tyre force, continued over the full slip range.

For one lumped wheel with static load Q [N], cornering stiffness C [N/rad] and friction mu::

    S = -(mu Q / pi) (sin 2 theta + 2 theta),   theta = atan(K tan alpha),   K = pi C / (4 mu Q)

This equals eqn (1) of Sayers & Stribersky for K |tan alpha| <= 1, where
``arcsin(2x / (1 + x^2)) = 2 atan x`` (x = K tan alpha); beyond it, eqn (1) as printed falls
again, whereas this form rises monotonically to mu Q (dS/d tan alpha = -C / (1 + x^2)^2 < 0).
Its Taylor series in t = tan alpha is ``S = -C t (1 - (2/3) K^2 t^2 + (3/5) K^4 t^4 - ...)``.

References
----------
M. W. Sayers and A. Stribersky, "Computer algebra in nonlinear analyses of the straightline
stability of combination vehicles", eqn (1). A. Schallamach and D. M. Turner, "The wear of slipping
wheels", Wear 3 (1960).
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction
from typing import Any, ClassVar

from ._tyre_math import math_for


def _check_order(order: int) -> None:
    if isinstance(order, bool) or not isinstance(order, int) or order < 1:
        raise ValueError(f"order must be a positive integer, got {order!r}")


def _shape_series_coefficients(order: int) -> tuple[Fraction, ...]:
    """Exact Taylor coefficients of g(x) = sin(2 atan x) + 2 atan x = 2x/(1+x^2) + 2 atan x.

    Returns ``(g_1, g_3, ..., g_n)`` for the odd powers through ``order``: from
    ``2x/(1+x^2) = sum 2 (-1)^k x^(2k+1)`` and ``2 atan x = sum 2 (-1)^k x^(2k+1) / (2k+1)``.
    """
    return tuple(Fraction(2 * (-1) ** k) * (1 + Fraction(1, 2 * k + 1)) for k in range((order + 1) // 2))


@dataclass(frozen=True)
class SchallamachTurner:
    """The Schallamach-Turner law (see the module docstring); registered as ``schallamach-turner``."""

    name: ClassVar[str] = "schallamach-turner"

    @staticmethod
    def stiffness_ratio(load_N: Any, cornering_stiffness_N_per_rad: Any, mu: Any) -> Any:
        """K = pi C / (4 mu Q), dimensionless (per unit tan alpha)."""
        m = math_for(load_N, cornering_stiffness_N_per_rad, mu)
        return m.pi * cornering_stiffness_N_per_rad / (4 * mu * load_N)

    def lateral_force(self, tan_slip: Any, load_N: Any, cornering_stiffness_N_per_rad: Any, mu: Any) -> Any:
        """Lateral force S [N] of one lumped wheel; see :class:`~combistab.engines.TyreModel`.

        Parameters
        ----------
        tan_slip : float, ndarray or sympy.Expr
            tan(alpha), lateral over longitudinal velocity of the wheel point in its unit frame.
        load_N : float, ndarray or sympy.Expr
            Static vertical load Q of the wheel [N], > 0.
        cornering_stiffness_N_per_rad : float, ndarray or sympy.Expr
            Cornering stiffness C of the wheel [N/rad], > 0.
        mu : float, ndarray or sympy.Expr
            Friction level, > 0.
        """
        m = math_for(tan_slip, load_N, cornering_stiffness_N_per_rad, mu)
        k = self.stiffness_ratio(load_N, cornering_stiffness_N_per_rad, mu)
        theta = m.atan(k * tan_slip)
        return -(mu * load_N / m.pi) * (m.sin(2 * theta) + 2 * theta)

    def series_coefficients(
        self, load_N: Any, cornering_stiffness_N_per_rad: Any, mu: Any, *, order: int
    ) -> tuple[Any, ...]:
        """Coefficients (s_1, s_3, ..., s_n) of the odd Taylor series S = sum s_j tan(alpha)^j.

        ``s_(2i+1) = -(mu Q / pi) g_(2i+1) K^(2i+1)`` with g the exact rationals of
        ``sin(2 atan x) + 2 atan x``: s_1 = -C, s_3 = (2/3) C K^2, s_5 = -(3/5) C K^4. Exact
        (SymPy rationals) for SymPy arguments, floats otherwise.
        """
        _check_order(order)
        m = math_for(load_N, cornering_stiffness_N_per_rad, mu)
        k = self.stiffness_ratio(load_N, cornering_stiffness_N_per_rad, mu)
        if m.name == "sympy":
            import sympy

            def coefficient(c: Fraction) -> Any:
                return sympy.Rational(c.numerator, c.denominator)
        else:

            def coefficient(c: Fraction) -> Any:
                return float(c)

        return tuple(
            -(mu * load_N / m.pi) * coefficient(g) * k ** (2 * i + 1)
            for i, g in enumerate(_shape_series_coefficients(order))
        )

    def lateral_force_series(
        self,
        tan_slip: Any,
        load_N: Any,
        cornering_stiffness_N_per_rad: Any,
        mu: Any,
        *,
        order: int,
    ) -> Any:
        """Taylor polynomial of :meth:`lateral_force` in ``tan_slip`` through degree ``order``.

        Only odd powers appear (see :meth:`series_coefficients`); for SymPy arguments the result
        is an exact polynomial in ``tan_slip``.
        """
        coefficients = self.series_coefficients(load_N, cornering_stiffness_N_per_rad, mu, order=order)
        total = 0
        for i, c in enumerate(coefficients):
            total = total + c * tan_slip ** (2 * i + 1)
        return total
