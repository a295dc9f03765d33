"""The least-damped oscillatory mode of the linearised equations y' = A y.

Below a Hopf point this is the mode that sways the trailers: :func:`critical_mode` gives its
eigenvalue and eigenvector, :func:`critical_direction` the state where phi_1 peaks (the Fig. 5
disturbance direction), :func:`critical_mode_envelope` the envelope it gives a state from a start.
"""

from __future__ import annotations

import numpy as np


def _critical_index(values: np.ndarray) -> int:
    """Index of the eigenvalue with positive imaginary part and the largest real part."""
    oscillatory = np.flatnonzero(values.imag > 1e-9 * np.max(np.abs(values)))
    if len(oscillatory) == 0:
        raise ValueError("the linear equations have no oscillatory mode")
    return int(oscillatory[np.argmax(values.real[oscillatory])])


def critical_mode(linear: np.ndarray, phi_index: int = 0) -> tuple[complex, np.ndarray]:
    """(eigenvalue, eigenvector) of the least-damped oscillatory mode of ``linear`` (n, n).

    The eigenvalue is the one with positive imaginary part (omega > 0); the eigenvector, shape
    (n,) complex, is scaled so that its ``phi_index`` component is 1: the mode is
    y(t) = a Re(vector exp(i omega t)), with phi_1 = a cos(omega t).
    """
    values, vectors = np.linalg.eig(linear)
    k = _critical_index(values)
    return complex(values[k]), vectors[:, k] / vectors[phi_index, k]


def critical_direction(linear: np.ndarray, phi_index: int = 0) -> np.ndarray:
    """The state of the critical mode (:func:`critical_mode`) where phi_1 peaks, per unit phi_1.

    Real part of the scaled eigenvector, shape (n,).
    """
    return np.real(critical_mode(linear, phi_index)[1])


def critical_mode_envelope(a: np.ndarray, y0: np.ndarray, times: np.ndarray, *, index: int = 0) -> np.ndarray:
    """Envelope of state ``index`` carried by the critical mode of y' = A y from ``y0``.

    The linear solution is sum_k c_k exp(lambda_k t) v_k with c = V^-1 y0; the critical pair
    contributes 2 |c_k v_k[index]| exp(Re(lambda_k) t), its envelope. a : (n, n); y0 : (n,);
    times [s] : (n_t,); returns (n_t,) in the units of the state. For a small disturbance, once
    the faster modes have decayed, the simulated oscillation follows it.
    """
    values, vectors = np.linalg.eig(a)
    k = _critical_index(values)
    c = np.linalg.solve(vectors, np.asarray(y0, dtype=complex))
    return 2.0 * abs(c[k] * vectors[index, k]) * np.exp(values[k].real * np.asarray(times))
