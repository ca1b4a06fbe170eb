"""The typed case spec: one contract shared by the CLI, the workflows and the service.

A case is plain data (a dict, from YAML or JSON elsewhere: the engine opens no
file). `CaseSpec.model_validate(d)` checks every field with physical sense and
`resolve_case(base, overrides)` applies dotted overrides (``resolution.dx``).
The derived geometry (zone edges, automatic lengths) lives in `layout()` so that
every consumer reads the same numbers.
"""

from __future__ import annotations

import copy
import difflib
import math
import re
from dataclasses import dataclass
from typing import Annotated, Any, Literal

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    ValidationError,
    field_validator,
    model_validator,
)

from engine.kernels.smoothing import KERNEL_IDS, support_radius
from engine.waves.stokes import G, check_wave, wavenumber
from engine.waves.theory import resolve_theory

NAME_PATTERN = r"^[A-Za-z0-9][A-Za-z0-9_.\-]{0,63}$"
_NAME_RE = re.compile(NAME_PATTERN)

PosFloat = Annotated[float, Field(gt=0, allow_inf_nan=False)]
FiniteFloat = Annotated[float, Field(allow_inf_nan=False)]

# Hard resource ceilings: a case beyond these is refused before anything runs.
MAX_DURATION_S = 3600.0
MAX_PARTICLES = 5_000_000
# A wave needs a few particles over its height: below 2 it is refused, below 4 the
# case runs with a warning (the coarsest level of a resolution study, dx0 = 0.04 m
# for H = 0.1 m, sits there on purpose).
MIN_HEIGHT_OVER_DX = 2.0
GOOD_HEIGHT_OVER_DX = 4.0


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    @model_validator(mode="before")
    @classmethod
    def _suggest_unknown(cls, data: Any) -> Any:
        if isinstance(data, dict):
            known = set(cls.model_fields)
            for key in data:
                if key not in known:
                    near = difflib.get_close_matches(str(key), sorted(known), n=1, cutoff=0.5)
                    hint = f"; did you mean '{near[0]}'?" if near else f"; valid keys: {', '.join(sorted(known))}"
                    raise ValueError(f"unknown key '{key}'{hint}")
        return data


class WaveSpec(_Strict):
    theory: Literal["auto", "airy", "stokes2", "stream_function"] = Field(
        "auto", description="wave theory of the generated wave and of the gauges' reference: airy, stokes2, "
        "stream_function (Rienecker-Fenton), or auto: the lowest order within 1 % of H in surface and 0.25 % "
        "in celerity of the stream function for this H, T, d (summary.json's wave_theory says which and why)")
    height: PosFloat = 0.1
    period: PosFloat = 1.2
    ramp_periods: Annotated[float, Field(ge=0, le=100, allow_inf_nan=False)] = 2.0


class TankSpec(_Strict):
    length: PosFloat | None = 1.0
    relaxation_length: PosFloat | None = None


class BeachSpec(_Strict):
    slope: Annotated[float, Field(gt=0.01, le=1.0, allow_inf_nan=False)] = 1.0 / 6.0
    toe_distance: Annotated[float, Field(ge=0, allow_inf_nan=False)] = 1.0


class ResolutionSpec(_Strict):
    dx: Annotated[float, Field(gt=0.0005, le=1.0, allow_inf_nan=False)] = 0.02
    h_over_dx: Annotated[float, Field(ge=1.0, le=2.0, allow_inf_nan=False)] = 1.2


class NumericsSpec(_Strict):
    kernel: Literal["gaussian", "wendland"] = "gaussian"
    delta: Annotated[float, Field(ge=0, le=1, allow_inf_nan=False)] = 0.1
    alpha: Annotated[float, Field(ge=0, le=1, allow_inf_nan=False)] = 0.001
    cfl: Annotated[float, Field(gt=0, le=2.0, allow_inf_nan=False)] = 0.2
    sound_speed_factor: Annotated[float, Field(ge=1, le=100, allow_inf_nan=False)] = 10.0
    dt: PosFloat | None = None
    # how open (buffer) particles get their pressure: see engine/boundary/open_zone.py
    open_pressure: Literal["extrapolate", "orlanski", "orlanski_lagrangian", "theory", "theory_inflow"] = "theory_inflow"
    # how an open zone gets new particles: `refill` fills the free sites of its outer column (mass
    # conserving); `clone` is the paper's rule, one 4 dx0 further out per particle that enters the
    # tank, which empties the zone in an oscillating flow (engine/boundary/tank.py, docs/method.md)
    open_creation: Literal["refill", "clone"] = "refill"
    # the refill's block radius set each wave period so that the inflow passes into the tank what the
    # outflow takes out (engine/boundary/flux_balance.py); false: the fixed REFILL_BLOCK = 0.9 dx0.
    # null (default): on where the tank has both an inflow and an outflow open zone (paper-stokes at
    # dx0 = 0.01 m: MAE_a 1.80 % against 3.09 %, mass +0.07 % against +0.63 %; at 0.02 and 0.04 m
    # within the runs' spread, docs/validation.md), off on a beach, where it has not been measured
    refill_balance: bool | None = None
    # no-penetration: a fluid particle that reaches a wall's line is put back on it and loses its
    # velocity into the wall (engine.scene.walls.hold_off_walls). null: on for `scene: beach`, whose
    # backwash film is thinner than the ghost layer (paper-beach crossed its slope without it), off
    # elsewhere, where the ghosts alone are the method (method.md section 3) and the stability
    # suite's must-fail rows measure where they fail
    no_penetration: bool | None = None
    # particles that leave the domain box are deleted and counted (`particles_lost` in the report)
    # up to this many over the run; one more ends the run (escaped_domain). null: 0.1 % of the mobile
    # particles on a beach, where a lone particle of a run-up jet can skid up the frictionless slope
    # and over its top end (paper-beach, 0.02 m, 8.22 s), none elsewhere
    lost_particles_allowed: Annotated[int, Field(ge=0)] | None = None
    # fluid density outside [0.8, 1.2] rho0 stops the run (density_out_of_band) once the band has been left
    # (by any particle) at every step for longer than this many acoustic times h/c0, and at once beyond
    # [0.7, 1.3] rho0. A swash front that hits the slope compresses a particle past 1.2 rho0 for about a
    # millisecond, and the field relaxes (paper-beach at dx0 = 0.01 m, 36.20 s: 1.256 rho0 for 9 steps,
    # 0.65 ms = 1.4 h/c0, then [0.90, 1.05] rho0 within 11 ms, docs/beach.md); a blow-up stays out or passes
    # the outer band. 0: the band stops the run at once, the rule until session 14. Each excursion is
    # reported (`density_excursions`).
    density_excursion_acoustic: Annotated[float, Field(ge=0, le=1000, allow_inf_nan=False)] = 10.0
    # a tank closed at the far end (a beach) must carry the wave's Stokes transport back: true adds
    # the return current -g H^2 / (8 c d) (ramped as H^2) to the inflow's prescribed u and to R1's
    # target. null (default): on where the tank has an inflow open zone and no outflow (a beach:
    # paper-beach at dx0 = 0.04 m gained mass nine times as fast without it; at 0.02 m with it the
    # level drifted 0.031 H over 20 periods, docs/beach.md), off elsewhere
    return_current: bool | None = None
    # relaxation zones blend u with weight a_r(chi) (method.md section 4) applied as a_r^(N dt / T):
    # as strong per unit time as one blend every T/N, whatever dt is. null blends literally once per
    # step, which at SPH time steps (~5000 per period at dx0 = 0.02 m) makes the zones nearly rigid
    # and reflective (K_r 9 % against 3.7 % with N = 300 on paper-stokes; docs/method.md)
    relaxation_steps_per_period: Annotated[float, Field(ge=4, le=1e6, allow_inf_nan=False)] | None = 300.0
    # the same for R2 alone (the absorbing zone); null: as relaxation_steps_per_period. R1 pins the
    # generated wave to the theory; R2 absorbs a wave that arrives ahead of the second-order theory
    # (third-order speed-up), and the harder it forces, the more it reflects (docs/validation.md)
    relaxation_outflow_steps_per_period: Annotated[float, Field(ge=4, le=1e6, allow_inf_nan=False)] | None = None
    # a PI controller holds the tank's period-mean fluid mass at its still-water value with a uniform
    # current at one open boundary, time constant this many wave periods; null (default): off. It
    # compensated the clone rule's mass deficit; with the refill it raised the fluid-zone level
    # (docs/method.md, engine/boundary/level_control.py)
    level_control_periods: Annotated[float, Field(ge=0.5, le=1000, allow_inf_nan=False)] | None = None
    # the ghosts' velocity (method.md section 3): `free_slip` mirrors the normal component only
    # (u_g = u_m - 2 (u_m.n) n); `no_slip` gives the viscous term u_g = -u_m, so it drags the fluid
    # next to every wall, the beach's slope included, while continuity keeps the free-slip velocity
    # (Marrone et al. 2011). null (default): `no_slip` on `scene: beach`, whose frictionless slope let
    # the swash run up 1.28 x Hunt (no slip: 0.94 x, paper-beach at dx0 = 0.02 m over 20 periods,
    # docs/beach.md), `free_slip` elsewhere (the wave tanks' bottom and walls)
    wall_slip: Literal["free_slip", "no_slip"] | None = None
    # the fluid-ghost pair's pressure force -(P_i + P_g) grad W V_g / rho_i (method.md section 2, with the
    # ghosts' P of section 3) may pull: true (default) is the method. false takes the pair's sum as
    # max(P_i + P_g, 0), so a wall pushes and never pulls. At dx0 = 0.01 m a swash droplet in tension
    # (P = -21 kPa) on paper-beach's slope was pulled onto it at 1,700 m/s^2, which the no-penetration
    # rule cancels, and pushed up it at 490 m/s^2, to 9.6 m/s (docs/beach.md, session 13); not yet
    # measured over a whole run
    ghost_tension: bool = True
    # the ghosts' velocity in continuity: `mirror` (the method) is their free-slip mirror velocity
    # u_m - 2 (u_m.n) n; `wall` is the wall's own, zero (the ghosts never move), so a fluid particle's density
    # follows its packing against them. With `mirror`, the fluid next to paper-beach's inclined ghost
    # lattice packed 10 % closer than the lattice by 12 s with its density unchanged, under a pressure
    # layer 0.24 rho0 g H below hydrostatic at 9-10 s; with `wall`: packing +1.8 %, layer -0.01 (0.02 m,
    # docs/beach.md session 23). Over 20 periods at 0.02 m `wall` halved the noise figure (0.115 against
    # 0.235; at 0.04 m 0.109 against 0.166) and the reflection (K_r 3.9 % against 7.8 %), and the run-up
    # per period ran 0.12-0.16 m instead of 0.10-0.27 m (session 24); paper-stokes' MAE_p was 0.2 points
    # higher with it. null (default): `wall` on `scene: beach`, `mirror` elsewhere
    ghost_continuity: Literal["mirror", "wall"] | None = None
    # a ghost whose mirror point has a sparse fluid neighbourhood, a Shepard sum s = sum_j W_j V_j below this
    # (about 1 in the bulk, 0.5 at a flat free surface), takes the mirror's pressure scaled by s / this value;
    # 0 is the method (method.md section 3). At dx0 = 0.01 m a swash droplet of five particles on
    # paper-beach's slope (2-6 fluid and 15-21 ghost neighbours) rang at +-150 kPa: its ghosts, fitted to
    # the droplet alone, copied its pressure, pulled it into the slope in tension and pushed it off
    # compressed, until it passed 1.3 rho0 (36.4887 s); a smaller step after the first excursion did not
    # stop it, 0.5 did to 38.6 s (docs/beach.md, session 17), and 0.2 too (session 18). At 0.02 m over 40 s
    # the method diverged the same way at 33.53 s, and 0.5, from t = 0 or from the 32 s state, did not; with
    # it the run-up was 0.95 x Hunt over 15 periods (session 19). null (default): 0.5 on `scene: beach`,
    # 0 elsewhere (under water and at a flat free surface the two are the same)
    ghost_dry_taper: Annotated[float, Field(ge=0, le=1, allow_inf_nan=False)] | None = None


def _check_name(v: str) -> str:
    if not _NAME_RE.fullmatch(v):
        raise ValueError(
            "must be 1-64 characters of letters, digits, '_', '.', '-', starting with a letter or digit"
        )
    if ".." in v:
        raise ValueError("must not contain '..'")
    return v


class GaugeSpec(_Strict):
    name: str
    x: FiniteFloat

    _name = field_validator("name")(classmethod(lambda cls, v: _check_name(v)))


class ProbeSpec(_Strict):
    name: str
    x: FiniteFloat
    z: FiniteFloat

    _name = field_validator("name")(classmethod(lambda cls, v: _check_name(v)))


class OutputSpec(_Strict):
    gauge_rate_hz: Annotated[float, Field(gt=0, le=10000, allow_inf_nan=False)] = 50.0


class AnalysisSpec(_Strict):
    window: tuple[FiniteFloat, FiniteFloat] | None = None

    @field_validator("window")
    @classmethod
    def _ordered(cls, v):
        if v is not None and not (0 <= v[0] < v[1]):
            raise ValueError("must be [t0, t1] with 0 <= t0 < t1")
        return v


class CaseSpec(_Strict):
    name: str = "case"
    scene: Literal["still_water", "wave_tank", "beach"] = "still_water"
    water_depth: Annotated[float, Field(gt=0, le=100, allow_inf_nan=False)] = 0.5
    wave: WaveSpec = WaveSpec()
    tank: TankSpec = TankSpec()
    beach: BeachSpec | None = None
    resolution: ResolutionSpec = ResolutionSpec()
    numerics: NumericsSpec = NumericsSpec()
    boundary: Literal["open_relaxation", "relaxation_only", "open_only"] = "open_relaxation"
    duration: Annotated[float, Field(gt=0, le=MAX_DURATION_S, allow_inf_nan=False)] = 3.0
    gauges: list[GaugeSpec] = Field(default_factory=list, max_length=64)
    probes: list[ProbeSpec] = Field(default_factory=list, max_length=64)
    output: OutputSpec = OutputSpec()
    analysis: AnalysisSpec = AnalysisSpec()
    allow_outside_validity: bool = False

    _name = field_validator("name")(classmethod(lambda cls, v: _check_name(v)))

    @model_validator(mode="after")
    def _physics(self) -> "CaseSpec":
        d, dx = self.water_depth, self.resolution.dx
        if d / dx < 10:
            raise ValueError(f"resolution.dx: {dx} m gives water_depth/dx = {d / dx:.1f}; need >= 10 (use dx <= {d / 10:g})")
        if self.scene != "still_water":
            H = self.wave.height
            if H / dx < MIN_HEIGHT_OVER_DX:
                raise ValueError(
                    f"resolution.dx: {dx} m gives wave.height/dx = {H / dx:.1f}; need >= {MIN_HEIGHT_OVER_DX:g} "
                    f"(>= {GOOD_HEIGHT_OVER_DX:g} for accuracy; use dx <= {H / GOOD_HEIGHT_OVER_DX:g})"
                )
            try:
                theory = resolve_theory(self.wave.theory, H, self.wave.period, d)
                check_wave(H, self.wave.period, d, theory, self.allow_outside_validity)
            except ValueError as e:
                raise ValueError(f"wave: {e}") from None
        if self.scene == "beach" and self.beach is None:
            raise ValueError("beach: required for scene 'beach' (e.g. {slope: 0.1667, toe_distance: 1.0})")
        if self.scene == "beach" and self.boundary == "relaxation_only":
            raise ValueError("boundary: a beach scene needs an open inflow; use open_relaxation or open_only")
        if self.scene == "still_water" and (self.tank.length is None):
            raise ValueError("tank.length: a still-water tank needs a length in m")
        lay = layout(self)
        for gauge in self.gauges:
            if not (lay.fluid_x0 - 1e-9 <= gauge.x <= lay.fluid_x1 + 1e-9):
                raise ValueError(
                    f"gauges: gauge '{gauge.name}' at x = {gauge.x} m is outside the fluid zone "
                    f"[{lay.fluid_x0:.4g}, {lay.fluid_x1:.4g}] m"
                )
        for probe in self.probes:
            if not (lay.x_min <= probe.x <= lay.x_max) or not (-lay.depth_at(probe.x) <= probe.z <= 0.0):
                raise ValueError(f"probes: probe '{probe.name}' at (x={probe.x}, z={probe.z}) is not under water in the tank")
        if len({g.name for g in self.gauges}) != len(self.gauges):
            raise ValueError("gauges: names must be unique")
        if len({p.name for p in self.probes}) != len(self.probes):
            raise ValueError("probes: names must be unique")
        c0 = sound_speed(self)
        h = self.resolution.h_over_dx * dx
        if self.numerics.dt is not None and self.numerics.dt > 0.3 * h / c0:
            raise ValueError(
                f"numerics.dt: {self.numerics.dt:g} s breaks the acoustic bound 0.3 h/c0 = {0.3 * h / c0:.3g} s; "
                "lower it or set it to null (adaptive)"
            )
        n_est = estimate_particles(self)
        if n_est > MAX_PARTICLES:
            raise ValueError(f"resolution.dx: about {n_est:,} particles exceeds the limit {MAX_PARTICLES:,}; use a coarser dx")
        return self


def case_warnings(spec: CaseSpec) -> list[str]:
    """Accepted but doubtful settings, recorded in summary.json."""
    out = []
    if spec.scene != "still_water":
        ratio = spec.wave.height / spec.resolution.dx
        if ratio < GOOD_HEIGHT_OVER_DX:
            out.append(f"wave.height/dx = {ratio:.1f} < {GOOD_HEIGHT_OVER_DX:g}: coarse, expect a large amplitude error")
        w = spec.wave
        out += check_wave(w.height, w.period, spec.water_depth,
                          resolve_theory(w.theory, w.height, w.period, spec.water_depth), spec.allow_outside_validity)
    return out


def expected_max_speed(spec: CaseSpec) -> float:
    """The largest flow speed the scene should see (m/s), for the c0 >= 10 u_max rule."""
    if spec.scene == "still_water":
        return 0.0
    d, H, T = spec.water_depth, spec.wave.height, spec.wave.period
    kd = wavenumber(T, d) * d
    orbital = math.pi * H / T / math.tanh(kd)
    if spec.scene == "beach":
        return max(orbital, math.sqrt(G * H))  # bore / run-up tongue speed ~ sqrt(g H)
    return orbital


def sound_speed(spec: CaseSpec) -> float:
    """c0 = f_c sqrt(g d) (method.md section 1), raised to 10 u_max if that is larger."""
    return max(spec.numerics.sound_speed_factor * math.sqrt(G * spec.water_depth), 10.0 * expected_max_speed(spec))


@dataclass(frozen=True)
class Layout:
    """Derived x-geometry of a case (m). x = 0 is the inflow open boundary."""

    length: float  # tank length from x = 0 to the outflow boundary / end wall / beach top
    wavelength: float | None
    relaxation_length: float  # 0 when the variant has none
    inflow_open: bool
    outflow_open: bool
    wall_left: bool
    wall_right: bool
    fluid_x0: float  # the fluid zone (between relaxation zones)
    fluid_x1: float
    x_min: float  # extent of water, open zones included
    x_max: float
    toe_x: float | None
    slope: float | None
    depth: float
    beach_top_z: float | None

    open_width: float = 0.0  # width of each open zone (m), 0 when the scene has none

    def depth_at(self, x: float) -> float:
        if self.toe_x is None or x <= self.toe_x:
            return self.depth
        return max(self.depth - (x - self.toe_x) * self.slope, 0.0)


MIN_OPEN_LAYERS = 4  # method.md section 4: an open zone of at least four particle layers


def open_zone_layers(spec: CaseSpec) -> int:
    """Particle layers of an open zone: enough to fill the kernel support of a fluid particle at the
    boundary (ceil(r_c / dx0): 4 for the Gaussian's 3h at h = 1.2 dx0, 6 at h = 2 dx0), at least 4."""
    h = spec.resolution.h_over_dx * spec.resolution.dx
    rc = support_radius(KERNEL_IDS[spec.numerics.kernel], h)
    return max(MIN_OPEN_LAYERS, math.ceil(rc / spec.resolution.dx - 1e-9))


def layout(spec: CaseSpec) -> Layout:
    d, dx = spec.water_depth, spec.resolution.dx
    open_w = open_zone_layers(spec) * dx
    if spec.scene == "still_water":
        L = float(spec.tank.length)
        if spec.beach is not None:
            # a closed tank whose right end is a plane slope from x = toe_distance to above still water
            toe = spec.beach.toe_distance
            top_z = 0.3 * d
            L = toe + (d + top_z) / spec.beach.slope
            return Layout(L, None, 0.0, False, False, True, False, 0.0, L, 0.0, L, toe, spec.beach.slope, d, top_z)
        return Layout(L, None, 0.0, False, False, True, True, 0.0, L, 0.0, L, None, None, d, None)
    wl = 2 * math.pi / wavenumber(spec.wave.period, d)
    has_relax = spec.boundary in ("open_relaxation", "relaxation_only")
    lr = (spec.tank.relaxation_length or wl) if has_relax else 0.0
    inflow_open = spec.boundary in ("open_relaxation", "open_only")
    if spec.scene == "wave_tank":
        L = spec.tank.length if spec.tank.length is not None else 2 * lr + wl
        if L <= 2 * lr + 2 * dx:
            raise ValueError(f"tank.length: {L} m leaves no fluid zone between two relaxation zones of {lr:.4g} m")
        return Layout(
            L, wl, lr, inflow_open, inflow_open, not inflow_open, not inflow_open,
            lr, L - lr, -open_w if inflow_open else 0.0, L + open_w if inflow_open else L,
            None, None, d, None, open_w if inflow_open else 0.0,
        )
    # beach: [open | R1 | toe_distance | slope up to above the run-up]
    beach = spec.beach
    toe = lr + beach.toe_distance
    top_z = max(3.0 * spec.wave.height, 0.3 * d)  # crest of the slope above still water
    L = toe + (d + top_z) / beach.slope
    return Layout(
        L, wl, lr, True, False, False, False, lr, L, -open_w, L, toe, beach.slope, d, top_z, open_w
    )


def estimate_particles(spec: CaseSpec) -> int:
    """Fluid particles (+ about 10 % ghosts/open) before anything runs."""
    lay = layout(spec)
    dx = spec.resolution.dx
    area = spec.water_depth * (lay.x_max - lay.x_min)
    if lay.toe_x is not None:
        area -= 0.5 * spec.water_depth**2 / lay.slope
    return int(1.1 * area / dx**2)


# ----------------------------------------------------------------- resolving

def _set_dotted(d: dict, key: str, value: Any) -> None:
    parts = key.split(".")
    if not all(parts):
        raise ValueError(f"--set {key}: empty key part")
    cur = d
    for p in parts[:-1]:
        if not isinstance(cur.get(p), dict):
            if cur.get(p) is None:
                cur[p] = {}
            else:
                raise ValueError(f"{key}: '{p}' is not a section")
        cur = cur[p]
    cur[parts[-1]] = value


def resolve_case(base: dict | CaseSpec, overrides: dict[str, Any] | None = None) -> CaseSpec:
    """Apply dotted overrides to a case dict and validate it (raises ValueError with one line)."""
    data = base.model_dump(mode="json") if isinstance(base, CaseSpec) else copy.deepcopy(base)
    if not isinstance(data, dict):
        raise ValueError("case: must be a mapping of fields")
    for k, v in (overrides or {}).items():
        _set_dotted(data, k, v)
    try:
        return CaseSpec.model_validate(data)
    except ValidationError as e:
        raise ValueError(format_validation_error(e)) from None


def format_validation_error(e: ValidationError) -> str:
    """One line naming the first bad field and the reason."""
    parts = []
    for err in e.errors()[:3]:
        loc = ".".join(str(p) for p in err["loc"])
        msg = err["msg"].removeprefix("Value error, ")
        parts.append(f"{loc}: {msg}" if loc and not msg.startswith(loc) else msg)
    return "; ".join(parts)
