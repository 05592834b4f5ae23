"""The excitation reference: a figure-eight driven at a modulated speed, so that a recording of
it makes every parameter of the reduced dynamics identifiable (model/identification.py).

The axle point follows the Gerono lemniscate of FigureEight, p = (a sin u, a/2 sin 2u), with

    u(t) = w t - (w eps / nu) sin(nu t),   du/dt = w (1 - eps cos nu t),   nu = 2 pi / T_m

so the speed swings between (1 - eps) and (1 + eps) times the figure-eight's: dv/dt is not
tied to v (m_v and c apart), the turns in both senses give omega^2 and omega v (m d) and
domega/dt (I_w). With T_m not a rational multiple of the lap time, no two laps are alike.
"""

from __future__ import annotations

import math

import numpy as np

from wmr_controller.common.numbers import number, positive
from wmr_controller.reference.flat import FigureEight


class Excitation(FigureEight):
    """FigureEight(size, peak_speed) at a speed modulated by ``modulation`` (eps, in [0, 0.9])
    with period ``modulation_period`` [s]; unbounded (duration None)."""

    def __init__(self, size, peak_speed, modulation=0.6, modulation_period=7.3, cg_offset=0.0):
        super().__init__(size, peak_speed, cg_offset)
        self.modulation = number(modulation, "trajectory.modulation", 0.0, 0.9)
        self.modulation_period = positive(modulation_period, "trajectory.modulation_period")
        self.duration = None

    def timing(self, t):
        w, eps = self.rate, self.modulation
        nu = 2.0 * math.pi / self.modulation_period
        s, c = np.sin(nu * t), np.cos(nu * t)
        return w * t - (w * eps / nu) * s, w * (1.0 - eps * c), w * eps * nu * s
