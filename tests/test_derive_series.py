"""The truncated-series algebra against SymPy's own series expansions."""

from __future__ import annotations

import pytest
import sympy
from combistab.derive._constant_pool import ConstantPool, coefficient_expression
from combistab.derive._series import SeriesConverter, SeriesSpace

x, y, V, a, b = sympy.symbols("x y V a b")
t = sympy.Symbol("t")

EXPRESSIONS = {
    "reciprocal": (a * x + y) / (V + a * x - b * y**2),
    "trig of small": sympy.sin(x * y + b * y) * sympy.cos(x) ** 3,
    "trig of constant plus small": sympy.sin(a + x) + sympy.cos(b - y),
    "atan and asin": sympy.atan(a * x + y) + sympy.asin(x - b * y),
    "square root": sympy.sqrt(V + x) * (a + y) ** 4,
    "negative power": (V - b * x) ** -3,
}


def back_to_sympy(pool, space, series):
    names, definitions = pool.definitions([node for _, node in series.terms.values()])
    values = {}
    for p, expr in definitions:
        values[p] = expr.subs(values)
    total = 0
    for key, coefficient in series.terms.items():
        monomial = sympy.Mul(*(v**e for v, e in zip(space.variables, space.exponents(key), strict=True)))
        total += coefficient_expression(coefficient, names).subs(values) * monomial
    return total


@pytest.mark.parametrize("order", [3, 5])
@pytest.mark.parametrize("name", sorted(EXPRESSIONS))
def test_series_equal_sympy_series(name, order):
    expr = EXPRESSIONS[name]
    pool = ConstantPool()
    space = SeriesSpace([x, y], order, pool)
    ours = back_to_sympy(pool, space, SeriesConverter(space)(expr))
    # Reference: scale the small variables by t and let SymPy expand in t.
    reference = sympy.series(expr.subs({x: t * x, y: t * y}), t, 0, order + 1).removeO().subs(t, 1)
    assert sympy.simplify(sympy.expand(ours - reference)) == 0


def test_mirror_images_fold_to_one_node():
    pool = ConstantPool()
    plus = pool.from_sympy((a + b) / (2 * V**2))
    minus = pool.from_sympy(-(a + b) / (2 * V**2))
    assert plus[1] == minus[1] and plus[0] == -minus[0]


def test_order_must_be_positive():
    with pytest.raises(ValueError, match="order must be a positive integer"):
        SeriesSpace([x], 0, ConstantPool())
