"""Mean-level control: hold the tank's period-mean fluid mass at its initial value.

An open boundary that prescribes the wave's horizontal velocity has no restoring force on the mean
water level: a level offset changes the mean flux through it only at second order, so any small
imbalance of the discrete in- and outflow (particles created, deleted, layers added at the
theoretical level) accumulates. With the literal relaxation blend the nearly rigid zones hid this;
with the per-time blend the 60 s paper-stokes run at dx0 = 0.02 m lost 7.7 % of its mass
(docs/method.md). The target wave has zero mean level, so the tank's period-mean mass should stay
at its still-water value M0.

Where the mass goes missing: with the per-time blend, paper-stokes at dx0 = 0.04 m (20 s, no control)
delivered 1.7 particles per period into the tank through the inflow against 5.0 out through the outflow
(the wave's Stokes mass transport g H^2 T / (8 c) is 5.4 per period at that dx0): the inflow open zone
thins out (15-20 % fewer particles per row) and a depression grows in R1 next to it (period-mean level
-74 mm at x = 0.1 m after 17 s, -4 mm in the fluid zone). R1's nearly rigid velocity cannot move mean
mass along it, so a current through R1 would not fill that hole; the controller therefore adds a
depth-uniform current u_c (positive = into the tank) to the open particles of the inflow only (of the
outflow when there is no inflow), so that the mass enters where it is missing, from the volume
deficit per unit width

    e(t) = (M0 - <M>_T(t)) / rho0,     u_c = (2 e / tau + I / tau^2) / d,     I = integral of e dt,

a PI law with critical damping for the closed loop de/dt = -d u_c + (drain), tau = N T
(`numerics.experimental.level_control_periods` = N). <M>_T is the boxcar mean of the fluid mass in [0, length]
over the last wave period (SAMPLES_PER_PERIOD samples), which removes the mass oscillation of the
waves in the tank at the wave frequency and its harmonics; the control starts once a full period of
samples is in. u_c changes only at sample times (piecewise constant), so resumed runs are exact.
"""

from __future__ import annotations

import math

import numpy as np

SAMPLES_PER_PERIOD = 24


class LevelControl:
    def __init__(self, period: float, depth: float, rho0: float, periods: float, mass0: float):
        self.period = period
        self.depth = depth
        self.rho0 = rho0
        self.tau = periods * period
        self.dt_sample = period / SAMPLES_PER_PERIOD
        self.mass0 = mass0
        self.buf = np.zeros(SAMPLES_PER_PERIOD)
        self.count = 0  # samples taken
        self.next_time = 0.0
        self.integral = 0.0  # of the volume deficit, m^2 s
        self.u_c = 0.0  # m/s, into the tank
        self.u_c_max = 0.0  # largest |u_c| so far, for the report

    def due(self, t: float) -> bool:
        """Whether a sample is due at t (the caller then measures the mass and calls update)."""
        return t >= self.next_time - 1e-9 * self.dt_sample

    def update(self, t: float, mass: float) -> bool:
        """Take a sample if one is due at t (mass = fluid mass in the tank now); True if u_c changed."""
        if not self.due(t):
            return False
        self.buf[self.count % SAMPLES_PER_PERIOD] = mass
        self.count += 1
        self.next_time = self.count * self.dt_sample
        if self.count < SAMPLES_PER_PERIOD:
            return False
        deficit = (self.mass0 - math.fsum(self.buf) / SAMPLES_PER_PERIOD) / self.rho0
        self.integral += deficit * self.dt_sample
        self.u_c = (2.0 * deficit / self.tau + self.integral / self.tau ** 2) / self.depth
        self.u_c_max = max(self.u_c_max, abs(self.u_c))
        return True

    # ---------------------------------------------------------- checkpoints
    def state_dict(self) -> dict:
        return {"buf": self.buf.copy(), "count": int(self.count), "next_time": float(self.next_time),
                "integral": float(self.integral), "u_c": float(self.u_c), "u_c_max": float(self.u_c_max),
                "mass0": float(self.mass0)}

    def load_state(self, st: dict) -> None:
        self.buf = np.array(st["buf"], dtype=np.float64)
        self.count = int(np.asarray(st["count"]).item())
        for name in ("next_time", "integral", "u_c", "u_c_max", "mass0"):
            setattr(self, name, float(np.asarray(st[name]).item()))
