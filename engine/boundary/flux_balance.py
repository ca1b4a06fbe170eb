"""Flux balance of the refill: the open zones pass into the tank as many particles as they take out.

Over a wave period of a periodic state the tank's mass returns to itself, so the particles that the
inflow passes into the tank (open -> fluid minus fluid -> open at x = 0) must equal those that the
outflow takes out (at x = length; none on a beach, whose tank is closed at the far end). The refill
(engine/boundary/tank.py) fills a site of the outer column when no particle lies within a block
radius r_b of it, and the density of the refilled columns follows 1/r_b. Measured at dx0 = 0.01 m
(paper-stokes, per period, resumed at 4 s, docs/method.md): r_b = 0.9 dx0 passed 100 in and 84
out, 0.95 dx0 86 / 86, 1.0 dx0 74 / 91; at 0.02 m 0.9 dx0 balances (22.7 / 23.0) and 0.95 dx0
drains (20 / 23). No one radius fits every dx0, so this controller sets it: at the end of each wave
period (from the end of the start-up ramp) it moves r_b by

    delta r_b = GAIN * (passed in - taken out) / S,

S the Stokes mass transport of the wave in particles per period, g H^2 T / (8 c dx0^2). From the
sweep above the inflow falls by ~2.8 S per unit of r_b, so GAIN = 0.2 corrects half of an
imbalance per period. r_b stays in [R_MIN, R_MAX]. The counts are whole particles, so the control is
exact on resume (its state is in the checkpoint).

The counts carry the noise of whole particles crossing, ~sqrt(2 S) a period, which moves r_b by
GAIN sqrt(2 / S) a period. The controller allows r_b a random walk of R_WALK = 0.03 dx0 a period (a
tenth of the span between the radius that balances at one dx0 and at the next, 0.9 and 0.95 dx0 at
0.01 and 0.02 m above): the gain is GAIN while GAIN sqrt(2 / S) <= R_WALK, i.e. S >= NOISE_S =
2 (GAIN / R_WALK)^2 = 89 particles a period, and falls as sqrt(S / NOISE_S) below, which keeps the
walk at R_WALK and settles more slowly (the time constant grows as 1 / gain). Without it r_b
random-walked over its whole range at S = 5.4 (paper-stokes at 0.04 m). S, and with it the gain, comes
from the case (H, T, d, dx0); GAIN, R_WALK and the bounds are in units of dx0 and of the imbalance.
"""

from __future__ import annotations

import numpy as np

GAIN = 0.2  # corrects about half of an imbalance a period (the inflow falls by ~2.8 S per unit of r_b)
R_WALK = 0.03  # dx0: the block radius's random walk a period that the count noise may cause
NOISE_S = 2.0 * (GAIN / R_WALK) ** 2  # particles per period: below it the gain falls with the count noise
R_MIN = 0.8  # dx0; below, refilled columns pack closer than 0.8 of the lattice
R_MAX = 1.1  # dx0; above, a site stays blocked by a particle a whole lattice spacing away


def gain_for(stokes_per_period: float) -> float:
    """The controller's gain: GAIN, scaled by sqrt(S / NOISE_S) below NOISE_S."""
    return GAIN * min(1.0, (max(stokes_per_period, 1.0) / NOISE_S) ** 0.5)


class FluxBalance:
    def __init__(self, period: float, t_start: float, stokes_per_period: float, r_block: float):
        self.period = period
        self.t_start = t_start
        self.scale = max(stokes_per_period, 1.0)
        self.gain = gain_for(self.scale)
        self.r_block = r_block
        self.next_time = t_start
        self.flows = np.zeros(4, dtype=np.int64)  # in->open at inflow, open->fluid at inflow, the same at the outflow
        self.mark = np.zeros(4, dtype=np.int64)  # flows at the start of the current period
        self.history: list[tuple[float, int, int, float]] = []  # (t, in, out, r_block) per period

    def update(self, t: float) -> None:
        """At each period end from t_start: the period's imbalance moves the block radius."""
        if t < self.next_time - 1e-9 * self.period:
            return
        if t >= self.t_start + 0.5 * self.period:
            d = self.flows - self.mark
            passed_in = int(d[1] - d[0])
            taken_out = int(d[2] - d[3])
            self.r_block = float(np.clip(self.r_block + self.gain * (passed_in - taken_out) / self.scale, R_MIN, R_MAX))
            self.history.append((float(t), passed_in, taken_out, self.r_block))
        self.mark[:] = self.flows
        self.next_time += self.period
        while self.next_time <= t:
            self.next_time += self.period

    # ---------------------------------------------------------- checkpoints
    def state_dict(self) -> dict:
        return {"r_block": float(self.r_block), "next_time": float(self.next_time),
                "flows": self.flows.copy(), "mark": self.mark.copy(),
                "history": np.array(self.history, dtype=np.float64).reshape(-1, 4)}

    def load_state(self, st: dict) -> None:
        self.r_block = float(np.asarray(st["r_block"]).item())
        self.next_time = float(np.asarray(st["next_time"]).item())
        self.flows = np.array(st["flows"], dtype=np.int64)
        self.mark = np.array(st["mark"], dtype=np.int64)
        self.history = [(float(t), int(i), int(o), float(r)) for t, i, o, r in np.asarray(st["history"]).reshape(-1, 4)]
