"""Butcher tableaux: each explicit Runge-Kutta method is data, stepped by one generic routine.

As in ``scipy.integrate._ivp.rk``: ``C`` nodes, ``A`` stage matrix (lower triangular, padded to
square), ``B`` weights, ``E`` error weights (B - B_hat, over all stages), ``P`` dense-output
coefficients (``y(t + theta h) = y + h K^T (P @ [theta, theta^2, ...])``).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Tableau:
    name: str
    order: int
    error_order: int
    C: np.ndarray
    A: np.ndarray
    B: np.ndarray
    E: np.ndarray
    P: np.ndarray

    @property
    def stages(self) -> int:
        return len(self.C)

    @property
    def fsal(self) -> bool:
        """First same as last: the last stage sits at the step's end with the weights B, so it
        is ``f`` at the new state, the next step's first stage."""
        return bool(self.C[-1] == 1.0 and np.array_equal(self.A[-1], self.B) and self.B[-1] == 0.0)


RK4 = Tableau(
    name="rk4",
    order=4,
    error_order=0,
    C=np.array([0.0, 0.5, 0.5, 1.0]),
    A=np.array(
        [[0.0, 0.0, 0.0, 0.0], [0.5, 0.0, 0.0, 0.0], [0.0, 0.5, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0]]
    ),
    B=np.array([1 / 6, 1 / 3, 1 / 3, 1 / 6]),
    E=np.zeros(4),
    # Cubic Hermite-equivalent dense output is not needed for RK4 (fixed grid); identity-like.
    P=np.array([[1.0], [0.0], [0.0], [0.0]]),
)

# Dormand & Prince (1980) 5(4), FSAL, with Shampine's 4th-order continuous extension
# (coefficients as in scipy's RK45).
DOPRI5 = Tableau(
    name="dopri5",
    order=5,
    error_order=4,
    C=np.array([0, 1 / 5, 3 / 10, 4 / 5, 8 / 9, 1, 1], dtype=float),
    A=np.array(
        [
            [0, 0, 0, 0, 0, 0, 0],
            [1 / 5, 0, 0, 0, 0, 0, 0],
            [3 / 40, 9 / 40, 0, 0, 0, 0, 0],
            [44 / 45, -56 / 15, 32 / 9, 0, 0, 0, 0],
            [19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729, 0, 0, 0],
            [9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656, 0, 0],
            [35 / 384, 0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84, 0],
        ],
        dtype=float,
    ),
    B=np.array([35 / 384, 0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84, 0], dtype=float),
    E=np.array(
        [-71 / 57600, 0, 71 / 16695, -71 / 1920, 17253 / 339200, -22 / 525, 1 / 40], dtype=float
    ),
    P=np.array(
        [
            [1, -8048581381 / 2820520608, 8663915743 / 2820520608, -12715105075 / 11282082432],
            [0, 0, 0, 0],
            [0, 131558114200 / 32700410799, -68118460800 / 10900136933, 87487479700 / 32700410799],
            [0, -1754552775 / 470086768, 14199869525 / 1410260304, -10690763975 / 1880347072],
            [0, 127303824393 / 49829197408, -318862633887 / 49829197408, 701980252875 / 199316789632],
            [0, -282668133 / 205662961, 2019193451 / 616988883, -1453857185 / 822651844],
            [0, 40617522 / 29380423, -110615467 / 29380423, 69997945 / 29380423],
        ],
        dtype=float,
    ),
)

TABLEAUX = {t.name: t for t in (RK4, DOPRI5)}

#: The arrays the jitted steppers take (numba freezes module-level arrays as constants).
RK4_A, RK4_B, RK4_C = RK4.A, RK4.B, RK4.C
DP_A, DP_B, DP_C, DP_E, DP_P = DOPRI5.A, DOPRI5.B, DOPRI5.C, DOPRI5.E, DOPRI5.P
