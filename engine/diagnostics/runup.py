"""Run-up on a plane slope: the highest wet point of the swash tongue.

The slope is the plane wall from the toe (toe_x, toe_z) rising at tan(beta)
for an along-slope length s_top. Every particle is put in the slope's frame:
s, the distance along the slope from the toe, and nd, the distance normal to
it into the fluid (nd < 0 is behind the wall).

Two estimates of the wet front are returned, both as the point *on the slope
surface* under the front (the laboratory definition of run-up: the vertical
elevation, above still water, of the highest point the water reaches on the
slope):

1. Kernel sum (the primary one). Along the line parallel to the slope at
   nd = offset (default half a particle spacing, the centre of the first
   particle layer) the kernel-weighted fluid fraction
       phi(s) = sum_j V_j W(r(s) - r_j)
   is scanned from above the highest candidate particle down the slope; the
   front is where phi first reaches threshold * phi_wall(offset), with
   phi_wall(offset) the fraction a fluid filling the whole half-plane above
   the wall gives at that offset (the wall truncates the kernel, so 1 is
   never reached there; the ratio makes the level the wall-corrected
   analogue of the gauges' 0.5, method.md section 6). With the default 0.5
   a film one particle layer thick counts as wet, one or two lone particles
   do not (a Gaussian kernel at h = 1.2 dx0: a layer gives phi/phi_wall of
   about 0.65, a single particle about 0.3, two about 0.45).
2. Highest particle: the highest fluid particle with nd <= band (default
   1.5 dx0) that has at least one other fluid particle within 2 dx0, so a
   lone droplet landing on the slope does not count.
3. Connected front: the highest fluid particle within the band that is
   linked to the sea by a chain of fluid particles, each within the kernel's
   support radius rc of the next (particles that interact), the chain starting
   under water half the toe depth below still water. It is the edge of the
   water continuous with the sea, read at particle resolution: a swash tongue
   thinner than a layer, whose particles lie one to three dx0 apart (below the
   kernel level of 1 where they are sparse), counts; a cluster left stranded higher
   up by an earlier uprush (paper-beach at dx0 = 0.02 m: three or four
   particles 0.1-0.2 m above the swash, sliding down at 0.2-0.5 m/s for
   seconds), which the top-down scan of 1 counts, does not.

All are resolution-limited: at rest on a slope they sit about one dx0 below
the still-water line (the thin edge of the wedge is thinner than a particle).
"""

from __future__ import annotations

import math
from functools import lru_cache
from typing import NamedTuple

import numpy as np
from numba import njit

from engine.kernels.forces import FLUID, WALL
from engine.kernels.smoothing import kernel_w, support_radius


class SlopeGeometry(NamedTuple):
    toe_x: float  # m
    toe_z: float  # m (z up from still water; the toe is at -depth)
    tan_beta: float
    s_top: float  # along-slope length from the toe to the crest of the slope (m)


class RunupSample(NamedTuple):
    z_kernel: float  # run-up elevation above still water, kernel-sum front (m); NaN if none
    x_kernel: float  # x of that point on the slope (m)
    z_particle: float  # run-up elevation from the highest wet particle (m); NaN if none
    x_particle: float
    min_normal_distance: float  # smallest nd of a fluid particle over the slope (m); <0: crossed
    n_below: int  # fluid particles more than dx0/2 behind the slope surface (crossed it)
    z_connected: float = math.nan  # run-up elevation of the front connected to the sea (m); NaN if none
    x_connected: float = math.nan


def slope_geometry(layout) -> SlopeGeometry:
    """The plane slope of a Layout (engine.case.layout) with toe_x, slope and beach_top_z."""
    if layout.toe_x is None or layout.slope is None:
        raise ValueError("the scene has no slope (layout.toe_x is None)")
    cos_b = 1.0 / math.sqrt(1.0 + layout.slope**2)
    return SlopeGeometry(float(layout.toe_x), -float(layout.depth), float(layout.slope),
                         float(layout.length - layout.toe_x) / cos_b)


@njit(cache=True)
def _wall_fraction(offset, h, kernel, rc, nq):
    """phi at distance `offset` above a wall with fluid filling the half-plane above it."""
    dq = 2.0 * rc / nq
    s = 0.0
    for a in range(nq):
        ya = -rc + (a + 0.5) * dq
        for b in range(nq):
            yb = -rc + (b + 0.5) * dq
            if offset + yb > 0.0:
                s += kernel_w(ya * ya + yb * yb, h, kernel)
    return s * dq * dq


@lru_cache(maxsize=64)
def wall_fraction(offset: float, h: float, kernel: int) -> float:
    """Kernel fluid fraction at `offset` (m) above a plane wall, fluid everywhere above it."""
    return float(_wall_fraction(offset, h, kernel, support_radius(kernel, h), 256))


@njit(cache=True)
def _root(parent, a):
    while parent[a] != a:
        parent[a] = parent[parent[a]]
        a = parent[a]
    return a


@njit(cache=True)
def _runup(first, n, x, z, m, rho, kind, toe_x, toe_z, tan_beta, s_top,
           dx0, h, rc, kernel, offset, band, phi_level):
    cos_b = 1.0 / math.sqrt(1.0 + tan_beta * tan_beta)
    sin_b = tan_beta * cos_b
    cap = n - first
    cs = np.empty(cap)
    cn = np.empty(cap)
    cv = np.empty(cap)
    cf = np.empty(cap, dtype=np.bool_)
    c = 0
    min_nd = 1e300
    n_below = 0
    reach = max(offset + rc, band + 2.0 * dx0)
    for i in range(first, n):
        if kind[i] == WALL or kind[i] < 0:  # ghosts, and deleted particles awaiting compaction
            continue
        ddx = x[i] - toe_x
        ddz = z[i] - toe_z
        s = ddx * cos_b + ddz * sin_b
        nd = -ddx * sin_b + ddz * cos_b
        if s < -rc or s > s_top + rc or nd > reach:
            continue
        if kind[i] == FLUID and 0.0 <= s <= s_top:
            if nd < min_nd:
                min_nd = nd
            if nd < -0.5 * dx0:  # crossed, as the divergence guard counts it (dx0/2 behind)
                n_below += 1
        cs[c] = s
        cn[c] = nd
        cv[c] = m[i] / rho[i]
        cf[c] = kind[i] == FLUID
        c += 1
    nan = math.nan
    if c == 0:
        return nan, nan, nan, nan, nan, n_below, nan, nan
    order = np.argsort(cs[:c])
    ss = cs[:c][order]
    sn = cn[:c][order]
    sv = cv[:c][order]
    sf = cf[:c][order]

    # 2. highest wet particle with a fluid neighbour within 2 dx0
    s_part = nan
    r2n = (2.0 * dx0) ** 2
    for a in range(c - 1, -1, -1):
        if not sf[a] or sn[a] > band or ss[a] > s_top:
            continue
        found = False
        b = a - 1
        while b >= 0 and ss[a] - ss[b] <= 2.0 * dx0:
            if sf[b] and (ss[a] - ss[b]) ** 2 + (sn[a] - sn[b]) ** 2 <= r2n:
                found = True
                break
            b -= 1
        b = a + 1
        while not found and b < c and ss[b] - ss[a] <= 2.0 * dx0:
            if sf[b] and (ss[a] - ss[b]) ** 2 + (sn[a] - sn[b]) ** 2 <= r2n:
                found = True
            b += 1
        if found:
            s_part = ss[a]
            break

    # 1. kernel-sum front along the line nd = offset, scanned down the slope
    s_kern = nan
    ds = 0.25 * dx0
    sq = min(ss[c - 1] + rc, s_top)
    hi = c  # candidates [lo, hi) lie within rc of sq in s
    prev = 0.0
    while sq >= 0.0:
        while hi > 0 and ss[hi - 1] > sq + rc:
            hi -= 1
        phi = 0.0
        b = hi - 1
        while b >= 0 and ss[b] >= sq - rc:
            phi += sv[b] * kernel_w((sq - ss[b]) ** 2 + (offset - sn[b]) ** 2, h, kernel)
            b -= 1
        if phi >= phi_level:
            s_kern = sq + ds * (phi - phi_level) / (phi - prev) if phi > prev else sq
            s_kern = min(s_kern, s_top)
            break
        prev = phi
        sq -= ds

    # 3. connected front: the highest fluid particle within the band that is linked to the sea by a chain of
    #    fluid particles each within rc of the next (union-find over the candidates, which are sorted by s)
    s_conn = nan
    parent = np.arange(c)
    for a in range(c):
        if not sf[a]:
            continue
        b = a + 1
        while b < c and ss[b] - ss[a] <= rc:
            if sf[b] and (ss[b] - ss[a]) ** 2 + (sn[b] - sn[a]) ** 2 <= rc * rc:
                ra = _root(parent, a)
                rb = _root(parent, b)
                if ra != rb:
                    parent[max(ra, rb)] = min(ra, rb)
            b += 1
    s_sea = max(0.5 * (-toe_z) / sin_b, 0.0) if sin_b > 0.0 else 0.0  # half the toe depth under still water
    a0 = -1
    for a in range(c):
        if sf[a] and ss[a] >= s_sea:
            a0 = a
            break
    if a0 >= 0 and ss[a0] - s_sea <= rc:  # water where the sea should be
        r0 = _root(parent, a0)
        for a in range(c - 1, a0 - 1, -1):
            if sf[a] and sn[a] <= band and ss[a] <= s_top and _root(parent, a) == r0:
                s_conn = ss[a]
                break

    zk = toe_z + s_kern * sin_b
    xk = toe_x + s_kern * cos_b
    zp = toe_z + s_part * sin_b
    xp = toe_x + s_part * cos_b
    zc = toe_z + s_conn * sin_b
    xc = toe_x + s_conn * cos_b
    return zk, xk, zp, xp, min_nd if min_nd < 1e299 else nan, n_below, zc, xc


def highest_wet_point(x, z, m, rho, kind, first: int, n: int, geometry: SlopeGeometry,
                      dx0: float, h: float, kernel: int, offset: float | None = None,
                      band: float | None = None, threshold: float = 0.5) -> RunupSample:
    """Run-up (m above still water) and its x on the slope: kernel-sum front, highest particle and connected
    front (the module doc).

    Particles [first, n) are read (ghosts are skipped by kind). offset: the
    scan line's distance above the slope (default 0.5 dx0); band: how close to
    the slope a particle must be to count as wet (default 1.5 dx0); threshold:
    the front level as a fraction of the wall-truncated full fraction.
    """
    offset = 0.5 * dx0 if offset is None else float(offset)
    band = 1.5 * dx0 if band is None else float(band)
    if not (offset > 0 and band > 0 and 0 < threshold < 1):
        raise ValueError("offset and band must be > 0 and threshold in (0, 1)")
    rc = support_radius(kernel, h)
    level = threshold * wall_fraction(round(offset, 12), h, kernel)
    g = geometry
    zk, xk, zp, xp, mnd, nb, zc, xc = _runup(int(first), int(n), x, z, m, rho, kind, g.toe_x, g.toe_z,
                                             g.tan_beta, g.s_top, dx0, h, rc, kernel, offset, band, level)
    return RunupSample(float(zk), float(xk), float(zp), float(xp), float(mnd), int(nb), float(zc), float(xc))


def runup_of(sim, geometry: SlopeGeometry | None = None, **kw) -> RunupSample:
    """highest_wet_point for a Simulation (reads sim.P, sim.scene; writes nothing)."""
    P, sc = sim.P, sim.scene
    g = geometry if geometry is not None else slope_geometry(sc.layout)
    return highest_wet_point(P.x, P.z, P.m, P.rho, P.kind, P.ng, P.n, g, sc.dx, sc.h, sc.kernel, **kw)
