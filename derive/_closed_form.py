"""K3 as a closed-form expression in V and the parameters (from the truncated equations).

At a Hopf point of A = A(V), with M = A - i omega I, every column of adj(M) is a right
eigenvector and every row a left one (M adj(M) = adj(M) M = det(M) I = 0). With q~ = adj(M)[:, j]
and l = adj(M)[j, :] (l^T A = i omega l^T, so conj(p) = l up to scale), the normalization-free form
of :mod:`._normal_form`'s K3 is

    K3 = Re[ l . C(q~, q~, conj q~) / (2 (l . q~) |q~|^2) ],

with C the symmetric trilinear form of the cubic terms, written out monomial by monomial. For the
characteristic polynomial lambda^n + a_(n-1) lambda^(n-1) + ... + a_0, omega^2 at a Hopf point is
a root of the real and imaginary parts of chi(i omega) = 0; for n = 4 (the two-unit vehicle),
omega^2 = a_1 / a_3. Everything is a SymPy expression in V and the generated p_k, whose
definitions come with it: no numerical eigen-solver enters.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import sympy

from ._constant_pool import coefficient_expression
from ._truncation import TruncatedEquations


@dataclass(frozen=True)
class ClosedFormK3:
    """K3(V) = ``expression`` (valid at V = V_c), a chain of named definitions.

    ``definitions`` lists (symbol, expr) in evaluation order: the generated p_k, then omega, the
    eigenvector entries q_i, l_i, qbar_i, the numerator N and denominator D; substituting them in
    turn gives the explicit expression in V and the vehicle parameters (real symbols).
    """

    expression: sympy.Expr
    omega: sympy.Expr
    definitions: list[tuple[sympy.Symbol, sympy.Expr]]
    speed: sympy.Symbol

    def evaluate(self, values: dict[sympy.Symbol, float], speed: float) -> float:
        """Numeric K3 at ``speed`` for parameter values (by symbol name or symbol)."""
        numbers = {sympy.Symbol(str(k), real=True): float(v) for k, v in values.items()}
        numbers[self.speed] = float(speed)
        for name, expr in self.definitions:
            value = complex(sympy.N(expr.xreplace(numbers), 30))
            numbers[name] = sympy.Float(value.real, 30) if value.imag == 0 else sympy.sympify(value)
        return float(sympy.N(self.expression.xreplace(numbers).doit(), 30))


def _trilinear(cubic_rows, a, b, c):
    """C(a, b, c) from the cubic monomials: each monomial's index list, all orderings."""
    out = []
    for terms in cubic_rows:
        total = 0
        for exponents, coefficient in terms:
            indices = [i for i, e in enumerate(exponents) for _ in range(e)]
            for i, j, k in itertools.permutations(indices):
                total += coefficient * a[i] * b[j] * c[k]
        out.append(total)
    return sympy.Matrix(out)


def k3_closed_form(truncated: TruncatedEquations) -> ClosedFormK3:
    """The closed form of K3 (module docstring); for a chain of two units (n = 4 states)."""
    n = len(truncated.states)
    if n != 4:
        raise ValueError(f"the closed form is implemented for the two-unit vehicle (4 states), not {n}")
    names, definitions = truncated.pool.definitions(truncated.roots())
    real = {
        s: sympy.Symbol(str(s), real=True)
        for s in {*names.values(), *(p for p, _ in definitions)}
        if s.is_Symbol
    }
    definitions = [(real[p], expr.xreplace(real)) for p, expr in definitions]
    space = truncated.space
    a = sympy.zeros(n, n)
    cubic_rows = []
    for i, row in enumerate(truncated.rows):
        terms = []
        for key, coefficient in row.terms.items():
            exponents = space.exponents(key)
            value = coefficient_expression(coefficient, names).xreplace(real)
            if sum(exponents) == 1:
                a[i, exponents.index(1)] = value
            elif sum(exponents) == 3:
                terms.append((exponents, value))
        cubic_rows.append(terms)
    # Intermediate quantities are named, each with its definition (as the p_k are), so that the
    # closed form stays a short chain of small expressions instead of one swollen expression.
    extra: list[tuple[sympy.Symbol, sympy.Expr]] = []

    def name(label: str, expr: sympy.Expr) -> sympy.Symbol:
        symbol = sympy.Symbol(label)
        extra.append((symbol, expr))
        return symbol

    lam = sympy.Symbol("lambda")
    chi = a.charpoly(lam).all_coeffs()  # [1, a3, a2, a1, a0]
    omega = name("omega", sympy.sqrt(name("a_1", chi[3]) / name("a_3", chi[1])))
    adjugate = (a - sympy.I * omega * sympy.eye(n)).adjugate(method="berkowitz")
    j = 0  # the column and row of the first articulation angle
    q = sympy.Matrix([name(f"q_{i}", adjugate[i, j]) for i in range(n)])
    left = sympy.Matrix([[name(f"l_{i}", adjugate[j, i]) for i in range(n)]])
    q_conjugate = sympy.Matrix([name(f"qbar_{i}", sympy.conjugate(q[i])) for i in range(n)])
    trilinear = _trilinear(cubic_rows, q, q, q_conjugate)
    numerator = name("N", sum(left[i] * trilinear[i] for i in range(n)))
    denominator = name(
        "D", 2 * sum(left[i] * q[i] for i in range(n)) * sum(q_conjugate[i] * q[i] for i in range(n))
    )
    expression = sympy.re(numerator / denominator, evaluate=False)
    definitions = definitions + extra
    return ClosedFormK3(
        expression=expression,
        omega=omega,
        definitions=definitions,
        speed=real.get(truncated.speed, truncated.speed),
    )
