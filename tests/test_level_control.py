"""The mean-level controller (engine/boundary/level_control.py) against a model tank.

The model: a tank of depth d that loses volume at a steady rate r (m^2/s, per unit width) through
its boundary, plus the controller's current u_c at the controlled boundary, and whose fluid mass
oscillates at the wave period (waves in the tank) on top of its mean. The PI law must bring the
period-mean deficit to zero and settle u_c at r/d, the current that cancels the drain.
"""

import math

import numpy as np
import pytest

from engine.boundary.level_control import SAMPLES_PER_PERIOD, LevelControl

RHO0 = 1000.0


def _model(rate, periods=3.0, period=1.2, depth=0.5, t_end=60.0, dt=1e-3, wave_mass=14.0):
    ctl = LevelControl(period, depth, RHO0, periods, mass0=3000.0)
    vol = 3.0  # m^2: mass0 / rho0
    t = 0.0
    worst_late = 0.0
    while t < t_end:
        mass = RHO0 * vol + wave_mass * math.sin(2 * math.pi * t / period)
        ctl.update(t, mass)
        vol += dt * (-rate + depth * ctl.u_c)
        t += dt
        if t > t_end - 10 * period:
            worst_late = max(worst_late, abs(vol - 3.0))
    return ctl, vol, worst_late


@pytest.mark.parametrize("rate", [3.3e-3, -2e-3])
def test_controller_cancels_a_steady_drain(rate):
    # rate 3.3e-3 m^2/s is the drain of the uncontrolled 60 s paper-stokes run at dx0 = 0.02 m
    ctl, vol, worst = _model(rate)
    assert ctl.u_c == pytest.approx(rate / 0.5, rel=0.03)
    # without control the tank would have lost |rate| * 60 s = 0.2 m^2 (33 mm over 6 m)
    assert worst < 0.02 * abs(rate) * 60.0


def test_controller_ignores_the_wave_oscillation():
    # no drain: the wave's mass oscillation alone must not drive a current of any size
    ctl, vol, worst = _model(0.0, wave_mass=14.0)
    assert abs(ctl.u_c) < 1e-4  # m/s, against wave orbital velocities of ~0.3 m/s
    assert ctl.u_c_max < 1e-3


def test_controller_waits_for_a_full_period_of_samples():
    ctl = LevelControl(1.2, 0.5, RHO0, 3.0, mass0=100.0)
    dt = 1.2 / SAMPLES_PER_PERIOD
    for i in range(SAMPLES_PER_PERIOD - 1):
        ctl.update(i * dt, 50.0)
    assert ctl.u_c == 0.0
    ctl.update((SAMPLES_PER_PERIOD - 1) * dt, 50.0)
    assert ctl.u_c > 0.0  # half the mass missing: a current into the tank


def test_controller_state_round_trips():
    a, _, _ = _model(1e-3, t_end=5.0)
    b = LevelControl(1.2, 0.5, RHO0, 3.0, mass0=0.0)
    b.load_state(a.state_dict())
    for t, m in ((5.05, 2990.0), (5.1, 2991.0), (5.15, 2992.0)):
        assert a.update(t, m) == b.update(t, m)
        assert a.u_c == b.u_c
    assert np.array_equal(a.buf, b.buf)
