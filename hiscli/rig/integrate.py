r"""A batched fixed-step integrator: classic Runge–Kutta 4 over an array of states (batch, n_states).

    k1 = f(t, x),  k2 = f(t + h/2, x + h k1/2),  k3 = f(t + h/2, x + h k2/2),  k4 = f(t + h, x + h k3)
    x ← x + h (k1 + 2 k2 + 2 k3 + k4)/6

Every run of the batch shares t and h, so one Python loop serves them all; f is vectorised over the batch.
Samples are taken every `record_every` steps: the observer receives (t, x, k1), i.e. the state and its
exact derivative there (accelerations come from the equations, not from differencing).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

Rhs = Callable[[float, np.ndarray], np.ndarray]
Observer = Callable[[float, np.ndarray, np.ndarray], np.ndarray]


def rk4(f: Rhs, x0: np.ndarray, dt: float, n_steps: int, *, t0: float = 0.0, record_every: int = 1,
        record_start: int = 0, observe: Observer | None = None) -> tuple[np.ndarray, np.ndarray | None]:
    """Integrate x' = f(t, x) for `n_steps` steps of `dt` from (t0, x0).

    Records `observe(t, x, f(t, x))` at steps j = record_start, record_start + record_every, … ≤ n_steps
    (j = n_steps included when it falls on the grid).  Returns (x at the end, records of shape
    (n_records, …observer shape) or None).
    """
    x = np.array(x0, dtype=float, copy=True)
    h, h2, h6 = dt, dt / 2.0, dt / 6.0
    rec_idx = range(record_start, n_steps + 1, record_every) if observe is not None else range(0)
    out = None
    i_rec = 0
    next_rec = rec_idx[0] if len(rec_idx) else -1
    for j in range(n_steps):
        t = t0 + j * h
        k1 = f(t, x)
        if j == next_rec:
            y = observe(t, x, k1)
            if out is None:
                out = np.empty((len(rec_idx),) + y.shape)
            out[i_rec] = y
            i_rec += 1
            next_rec = rec_idx[i_rec] if i_rec < len(rec_idx) else -1
        k2 = f(t + h2, x + h2 * k1)
        k3 = f(t + h2, x + h2 * k2)
        k4 = f(t + h, x + h * k3)
        x += h6 * (k1 + 2.0 * (k2 + k3) + k4)
    if next_rec == n_steps:
        t = t0 + n_steps * h
        y = observe(t, x, f(t, x))
        if out is None:
            out = np.empty((len(rec_idx),) + y.shape)
        out[i_rec] = y
    return x, out
