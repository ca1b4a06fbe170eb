"""The inflow open zone's particle rules in pure kinematics: no SPH, every particle moves with the
second-order Stokes velocity (u, w) of paper-stokes; the zone is [-W, 0] with W = 4 dx0 and the tank
x >= 0 holds particles too. Rules (engine/boundary/tank.py):

- `clone` (the paper's): an open particle that crosses x = 0 into the tank gets a clone at x - W,
  same height; a particle past x < -W is deleted;
- `refill` (the default): no clones; the free sites of the outer column (x = -W + dx0/2, dx0 apart
  up to dx0/2 below the theoretical surface there; free = no particle within 0.9 dx0, the engine's
  `free_sites`) get a particle; deletion as above.

Prints the zone's population against its initial one and the net particles passed into the tank
per period against the wave's Stokes mass transport g H^2 T / (8 c dx0^2), and against the same
flux through a zone 50 dx0 wide (whose outer edge the wave does not reach in the run: the true
Lagrangian transport of the discrete lattice).

    python -m validation.open_zone_kinematics --dx 0.02 --rule clone
"""

from __future__ import annotations

import argparse

import numpy as np

from engine.boundary.open_zone import free_sites, outer_column_sites
from engine.boundary.tank import REFILL_BLOCK
from engine.kernels.forces import FLUID, OPEN
from engine.waves.stokes import eta, stokes_volume_flux, velocity_arrays, wavenumber

G = 9.81


def run(dx: float, rule: str, periods: float = 12.0, width_cols: int = 4, height: float = 0.1,
        period: float = 1.2, depth: float = 0.5, block: float = REFILL_BLOCK) -> dict:
    k = wavenumber(period, depth)
    wave = (height, period, depth, k, 2, 2 * period)
    W = width_cols * dx
    xs = np.arange(-W + 0.5 * dx, 1.0, dx)
    zs = np.arange(-depth + 0.5 * dx, 0.0, dx)
    X, Z = np.meshgrid(xs, zs)
    x, z = X.ravel().copy(), Z.ravel().copy()
    is_open = x < 0
    n0 = int(is_open.sum())
    z_sites = outer_column_sites(depth, height, dx)
    free = np.zeros(z_sites.size, dtype=np.bool_)
    x_c = -W + 0.5 * dx
    dt = 0.25 * dx  # s: |u| < 0.4 m/s moves a particle at most dx0/10 per step
    t, net_in = 0.0, 0
    t_end = periods * period
    history = []
    while t < t_end - 1e-12:
        u1, w1 = velocity_arrays(x, z, t, *wave)
        u2, w2 = velocity_arrays(x + 0.5 * dt * u1, z + 0.5 * dt * w1, t + 0.5 * dt, *wave)
        x, z, t = x + dt * u2, z + dt * w2, t + dt
        now_open = x < 0
        entered = is_open & ~now_open
        net_in += int(entered.sum()) - int((~is_open & now_open).sum())
        if rule == "clone" and entered.any():
            x = np.concatenate([x, x[entered] - W])
            z = np.concatenate([z, z[entered]])
            now_open = np.concatenate([now_open, np.ones(int(entered.sum()), dtype=bool)])
        keep = x >= -W
        x, z, is_open = x[keep], z[keep], now_open[keep]
        if rule == "refill":
            level = eta(x_c, t, *wave)
            m = int(np.searchsorted(z_sites, level - 0.5 * dx, side="right"))
            if m:
                kind = np.where(is_open, OPEN, FLUID).astype(np.int8)
                free_sites(0, x.size, x, z, kind, x_c, z_sites[:m], block * dx, free[:m])
                add = z_sites[:m][free[:m]]
                if add.size:
                    x = np.concatenate([x, np.full(add.size, x_c)])
                    z = np.concatenate([z, add])
                    is_open = np.concatenate([is_open, np.ones(add.size, dtype=bool)])
        if int(round(t / dt)) % int(round(period / dt)) == 0:
            history.append((t, int(is_open.sum()), net_in))
    stokes = stokes_volume_flux(height, period, depth, G) * period / dx ** 2
    # transport per period over the last half of the run (after the ramp and the start)
    half = [h for h in history if h[0] >= 0.5 * t_end]
    rate = (half[-1][2] - half[0][2]) / ((half[-1][0] - half[0][0]) / period) if len(half) > 1 else float("nan")
    return {"dx": dx, "rule": rule, "width_cols": width_cols, "zone_initial": n0, "zone_final": history[-1][1],
            "zone_fill": history[-1][1] / n0, "transport_per_period": rate, "stokes_per_period": stokes,
            "history": history}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--dx", type=float, default=0.02)
    ap.add_argument("--rule", choices=("clone", "refill"), default="refill")
    ap.add_argument("--periods", type=float, default=12.0)
    ap.add_argument("--width-cols", type=int, default=4)
    ap.add_argument("--block", type=float, default=REFILL_BLOCK,
                    help="refill: a site is free when no particle lies within this many dx0 (the engine's REFILL_BLOCK)")
    a = ap.parse_args(argv)
    r = run(a.dx, a.rule, a.periods, a.width_cols, block=a.block)
    for t, n, net in r["history"]:
        print(f"t {t:6.2f} s  zone {n:5d} (initial {r['zone_initial']})  net into the tank {net:+6d}")
    print(f"{a.rule}, dx0 = {a.dx} m: zone {100 * r['zone_fill']:.0f} % full; {r['transport_per_period']:.1f} "
          f"particles per period into the tank (Stokes transport {r['stokes_per_period']:.1f})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
