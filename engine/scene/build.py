"""Spec -> particles on a regular lattice, ghost walls with mirror points, zones and grid bounds."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from engine.case import CaseSpec, Layout, layout, sound_speed
from engine.kernels.forces import FLUID, OPEN, WALL
from engine.kernels.smoothing import KERNEL_IDS, support_radius
from engine.scene.walls import nearest_on_polyline, segment_normals
from engine.waves.stokes import G

RHO0 = 1000.0


@dataclass
class Scene:
    spec: CaseSpec
    layout: Layout
    dx: float
    h: float
    rc: float
    kernel: int
    c0: float
    rho0: float
    gravity: float
    # particles: ghosts first ([0, ng)), then fluid and open particles
    x: np.ndarray
    z: np.ndarray
    rho: np.ndarray
    p: np.ndarray
    m: np.ndarray
    kind: np.ndarray
    ng: int
    # ghost geometry, aligned with particles [0, ng)
    xm: np.ndarray
    zm: np.ndarray
    nx: np.ndarray
    nz: np.ndarray
    walls: np.ndarray  # polyline (k, 2)
    wall_normals: np.ndarray
    bounds: tuple[float, float, float, float]  # grid x_lo, x_hi, z_lo, z_hi
    z_crest: float  # highest expected free surface (m above SWL)
    sx: float  # the lattice's spacings (m): dx0, adjusted so that whole layers fill the depth (sz)
    sz: float  # and the length of a tank closed at both ends (sx)
    extra: dict = field(default_factory=dict)


def _wall_polyline(spec: CaseSpec, lay: Layout, rc: float, z_top: float) -> np.ndarray:
    d = spec.water_depth
    if lay.wall_left and lay.wall_right:
        return np.array([[0.0, z_top], [0.0, -d], [lay.length, -d], [lay.length, z_top]])
    x_far_left = lay.x_min - 4 * rc
    if lay.toe_x is not None:
        start = [[0.0, z_top], [0.0, -d]] if lay.wall_left else [[x_far_left, -d]]
        return np.array(start + [[lay.toe_x, -d], [lay.length, lay.beach_top_z]])
    return np.array([[x_far_left, -d], [lay.x_max + 4 * rc, -d]])


def build_scene(spec: CaseSpec) -> Scene:
    lay = layout(spec)
    d = spec.water_depth
    dx = spec.resolution.dx
    h = spec.resolution.h_over_dx * dx
    kernel = KERNEL_IDS[spec.numerics.kernel]
    rc = support_radius(kernel, h)
    c0 = sound_speed(spec)
    z_crest = 0.0 if spec.scene == "still_water" else 1.5 * spec.wave.height
    if spec.scene == "beach":
        z_crest = lay.beach_top_z
    z_top = max(z_crest + rc, 0.1 * d)
    poly = _wall_polyline(spec, lay, rc, z_top)

    # One lattice for fluid and ghosts: x_i = (i + 1/2) sx, z_k = -d + (k + 1/2) sz. The spacings
    # are dx0 adjusted so that a whole number of layers fills the depth (and the length of a
    # tank closed at both ends): otherwise the still water level would sit below z = 0.
    sz = d / max(round(d / dx), 1)
    sx = lay.length / max(round(lay.length / dx), 1) if (lay.wall_left and lay.wall_right) else dx
    nlay = int(math.ceil(rc / min(sx, sz))) + 1
    x_from = lay.x_min - (nlay * sx if lay.wall_left else 0.0)
    x_to = lay.x_max + (nlay * sx if lay.wall_right else 0.0)
    i0 = int(math.floor(x_from / sx + 1e-9))
    i1 = int(math.ceil(x_to / sx - 1e-9))
    xs = (np.arange(i0, i1) + 0.5) * sx
    ztop_lattice = (lay.beach_top_z if lay.beach_top_z is not None else z_top)
    k1 = int(math.ceil((d + ztop_lattice) / sz))
    zs = -d + (np.arange(-nlay, k1) + 0.5) * sz
    X, Z = np.meshgrid(xs, zs, indexing="ij")
    X, Z = X.ravel(), Z.ravel()
    sd, near = nearest_on_polyline(X, Z, poly)

    inside_x = (X > lay.x_min) & (X < lay.x_max)
    fluid = (sd > 0) & (Z < 0.0) & inside_x
    ghost = (sd <= 0) & (sd >= -rc) & (Z <= z_top)
    ghost &= (X > lay.x_min - (rc if lay.wall_left else 0.0)) & (X < lay.x_max + (rc if lay.wall_right else 0.0))

    gx, gz = X[ghost], Z[ghost]
    gnear = near[ghost]
    xm = 2 * gnear[:, 0] - gx
    zm = 2 * gnear[:, 1] - gz
    nvec = np.stack([xm - gx, zm - gz], axis=1)
    nlen = np.linalg.norm(nvec, axis=1)
    nlen[nlen == 0] = 1.0
    nvec /= nlen[:, None]

    fx, fz = X[fluid], Z[fluid]
    fkind = np.full(fx.size, FLUID, dtype=np.int8)
    if lay.inflow_open:
        fkind[fx < 0.0] = OPEN
    if lay.outflow_open:
        fkind[fx > lay.length] = OPEN

    ng = gx.size
    x = np.concatenate([gx, fx])
    z = np.concatenate([gz, fz])
    kind = np.concatenate([np.full(ng, WALL, dtype=np.int8), fkind])
    p = np.where(z < 0, RHO0 * G * (-z), 0.0)
    p[:ng] = 0.0
    rho = RHO0 + p / c0**2
    m = rho * sx * sz
    m[:ng] = RHO0 * sx * sz

    margin = 2 * rc
    bounds = (
        float(x.min() - margin),
        float(x.max() + margin),
        float(z.min() - margin),
        float(max(z_top, z_crest) + max(d, 0.5)),
    )
    return Scene(
        spec=spec, layout=lay, dx=dx, h=h, rc=rc, kernel=kernel, c0=c0, rho0=RHO0, gravity=G,
        x=x, z=z, rho=rho, p=p, m=m, kind=kind, ng=ng,
        xm=xm, zm=zm, nx=nvec[:, 0].copy(), nz=nvec[:, 1].copy(),
        walls=poly, wall_normals=segment_normals(poly), bounds=bounds, z_crest=z_crest, sx=sx, sz=sz,
    )
