"""The typed case spec: one contract shared by the CLI, the workflows and the service.

A case is plain data (a dict, from YAML or JSON elsewhere: the engine opens no
file). `CaseSpec.model_validate(d)` checks every field with physical sense and
gives the numerics that pick by scene their scene's value (`scene_defaults`), so
the spec says what runs; `resolve_case(base, overrides)` applies dotted
overrides (``resolution.dx``).
The derived geometry (zone edges, automatic lengths) lives in `layout()` so that
every consumer reads the same numbers.
"""

from __future__ import annotations

import copy
import difflib
import json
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
    model_serializer,
    model_validator,
)

from engine.kernels.smoothing import KERNEL_IDS, support_radius
from engine.waves.irregular import COMPONENTS_MAX, COMPONENTS_MIN, F_MAX_FACTOR, F_MIN_FACTOR, N_DEFAULT, check_sea
from engine.waves.stokes import G, check_wave, group_velocity, wavenumber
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
            data = cls._migrate(data)
            known = set(cls.model_fields)
            for key in data:
                if key not in known:
                    near = difflib.get_close_matches(str(key), sorted(known), n=1, cutoff=0.5)
                    hint = f"; did you mean '{near[0]}'?" if near else f"; valid keys: {', '.join(sorted(known))}"
                    raise ValueError(f"unknown key '{key}'{hint}")
        return data

    @classmethod
    def _migrate(cls, data: dict) -> dict:
        """The section's keys as older case files wrote them, moved to where they are now (a section that
        moved keys overrides this)."""
        return data


class TableComponent(_Strict):
    """One component of a tabled sea (wave.spectrum: table)."""

    frequency: PosFloat = Field(description="Frequency f in Hz.")
    amplitude: Annotated[float, Field(ge=0, allow_inf_nan=False)] = Field(description="Amplitude a in m.")
    phase: FiniteFloat = Field(0.0, description="Phase phi in rad: the component is a cos(k x - 2 pi f t - phi).")


# the WaveSpec fields each kind of wave reads; the others it refuses, and its dump leaves them out
REGULAR_FIELDS = ("height", "period")
IRREGULAR_FIELDS = ("spectrum", "hs", "tp", "gamma", "components", "seed", "f_min", "f_max", "table", "crest",
                    "focus_x", "focus_t")
SPECTRUM_FIELDS = {
    "jonswap": ("hs", "tp", "gamma", "components", "seed", "f_min", "f_max"),
    "pierson_moskowitz": ("hs", "tp", "components", "seed", "f_min", "f_max"),
    "table": ("table",),
    "focused": ("tp", "gamma", "components", "f_min", "f_max", "crest", "focus_x", "focus_t"),
}
SPECTRUM_REQUIRED = {"jonswap": ("hs", "tp"), "pierson_moskowitz": ("hs", "tp"), "table": ("table",),
                     "focused": ("tp", "crest", "focus_x", "focus_t")}


class WaveSpec(_Strict):
    """The wave generated at the inflow (scenes wave_tank and beach; still_water ignores it): a regular wave
    (height, period) or, with theory irregular, a sea of linear components (spectrum and its fields). An
    irregular wave's height and period are set from it as the case is read, for what is sized on one wave
    (the resolution checks on H/dx0, the tank's automatic and relaxation lengths, which take the peak
    wavelength, the analysis windows): Hs and Tp (jonswap, pierson_moskowitz; for a table the Hs of its
    amplitudes, 4 sqrt(sum a^2 / 2), and the period of its largest one), 2 crest and Tp for a focused group."""

    theory: Literal["auto", "airy", "stokes2", "stream_function", "irregular"] = Field(
        "auto", description="Wave theory of the generated wave and of the gauges' reference: airy, stokes2, "
        "stream_function (Rienecker-Fenton), or auto: the lowest order within 1 % of H in surface and 0.25 % "
        "in celerity of the stream function for this H, T, d (summary.json's wave_theory says which and why); "
        "irregular: a linear sea or focused group of components (wave.spectrum), Wheeler-stretched, in scene "
        "wave_tank.")
    height: PosFloat = Field(0.1, description="Wave height H, crest to trough, in m (a regular wave; for an "
                             "irregular one it is set from the sea, see above).")
    period: PosFloat = Field(1.2, description="Wave period T in s (a regular wave; for an irregular one the "
                             "peak period).")
    ramp_periods: Annotated[float, Field(ge=0, le=100, allow_inf_nan=False)] = Field(
        2.0, description="The wave grows from still water over this many periods (peak periods for a sea; a "
        "half-cosine ramp); 0 starts at full height.")
    spectrum: Literal["jonswap", "pierson_moskowitz", "table", "focused"] = Field(
        "jonswap", description="theory irregular: jonswap (hs, tp, gamma) or pierson_moskowitz (hs, tp) "
        "random-phase seas of `components` equal frequency bins; table: the components of wave.table; "
        "focused: a NewWave group (Tromans et al. 1991) of the JONSWAP shape (gamma; 1 is the "
        "Pierson-Moskowitz shape) whose crests meet at focus_x, focus_t.")
    hs: PosFloat | None = Field(None, description="Significant wave height Hs = 4 sqrt(m0) in m (jonswap, "
                                "pierson_moskowitz); at most Miche's limit at the peak, 0.142 tanh(k_p d) L_p.")
    tp: PosFloat | None = Field(None, description="Peak period Tp in s (jonswap, pierson_moskowitz, focused).")
    gamma: Annotated[float, Field(ge=1, le=20, allow_inf_nan=False)] = Field(
        3.3, description="JONSWAP peak enhancement factor (jonswap, focused; 3.3 the mean of Hasselmann et al. "
        "1973, 1 the Pierson-Moskowitz shape).")
    components: Annotated[int, Field(ge=COMPONENTS_MIN, le=COMPONENTS_MAX)] = Field(
        N_DEFAULT, description="Number of components, equal frequency bins over [f_min, f_max]; the sea "
        "repeats after components / (f_max - f_min) s (80 Tp for 200 over the default band). Each relaxation "
        "and open particle sums them all every step: the cost grows with them.")
    seed: Annotated[int, Field(ge=0, le=2**63 - 1)] = Field(
        0, description="Seed of the random phases (numpy's default_rng): the same seed gives the same sea.")
    f_min: PosFloat | None = Field(None, description="Lower edge of the frequency band in Hz. null: 0.5 / Tp.")
    f_max: PosFloat | None = Field(None, description="Upper edge of the frequency band in Hz. null: 3 / Tp.")
    table: list[TableComponent] | None = Field(
        None, min_length=COMPONENTS_MIN, max_length=COMPONENTS_MAX,
        description="The components of spectrum table: frequency (Hz), amplitude (m), phase (rad).")
    crest: PosFloat | None = Field(None, description="Linear crest amplitude A in m of a focused group at its "
                                   "focus (the sum of the component amplitudes).")
    focus_x: FiniteFloat | None = Field(None, description="Where a focused group's crests meet, x in m; in the "
                                        "fluid zone.")
    focus_t: FiniteFloat | None = Field(
        None, description="When a focused group's crests meet, t in s; at least the ramp plus the travel from "
        "x = 0 to focus_x at the peak's group velocity plus one Tp, so the group leaves the boundary ramped up.")

    @property
    def irregular(self) -> bool:
        return self.theory == "irregular"

    @model_serializer(mode="wrap")
    def _dump_what_is_read(self, handler):
        """The fields this kind of wave reads: a regular wave's dump (and store key) is what it was before
        irregular seas; an irregular one's leaves out the height and period set from it."""
        data = handler(self)
        drop = (REGULAR_FIELDS + tuple(f for f in IRREGULAR_FIELDS if f not in ("spectrum",)
                                       + SPECTRUM_FIELDS[self.spectrum])) if self.irregular else IRREGULAR_FIELDS
        return {k: v for k, v in data.items() if k not in drop}

    @model_validator(mode="after")
    def _fields_of_the_kind(self) -> "WaveSpec":
        given = self.model_fields_set
        fields = type(self).model_fields

        def differs(name):  # given at another value than the default (a null clears an optional one)
            return name in given and getattr(self, name) != fields[name].default

        if not self.irregular:
            for name in IRREGULAR_FIELDS:
                if differs(name):
                    raise ValueError(f"wave.{name}: only for theory irregular (this wave is {self.theory})")
            return self
        for name in REGULAR_FIELDS:
            if name in given:
                raise ValueError(f"wave.{name}: an irregular wave's {name} is set from the sea "
                                 f"({'hs' if name == 'height' else 'tp'}, table or crest); leave it out")
        used = SPECTRUM_FIELDS[self.spectrum]
        for name in IRREGULAR_FIELDS:
            if name != "spectrum" and name not in used and differs(name):
                raise ValueError(f"wave.{name}: not read by spectrum {self.spectrum} (it reads "
                                 f"{', '.join(used)})")
        for name in SPECTRUM_REQUIRED[self.spectrum]:
            if getattr(self, name) is None:
                raise ValueError(f"wave.{name}: required for spectrum {self.spectrum}")
        if self.spectrum == "table" and not any(c.amplitude > 0.0 for c in self.table):
            raise ValueError("wave.table: every amplitude is 0; a sea needs one above 0")
        if self.spectrum != "table":
            fp = 1.0 / self.tp
            lo = F_MIN_FACTOR * fp if self.f_min is None else self.f_min
            hi = F_MAX_FACTOR * fp if self.f_max is None else self.f_max
            if not lo < fp < hi:
                name = "f_min" if lo >= fp else "f_max"
                raise ValueError(f"wave.{name}: the band [{lo:.4g}, {hi:.4g}] Hz must hold the peak 1/tp = "
                                 f"{fp:.4g} Hz")
        # set past the frozen model's guard, as it is being built: what is sized on one wave reads these
        object.__setattr__(self, "height", self.design_height())
        object.__setattr__(self, "period", self.design_period())
        return self

    def design_height(self) -> float:
        """The height an irregular wave is sized by (m): Hs, the table's Hs, or 2 crest of a focused group
        (its crest-to-trough scale at the focus, an upper bound: a NewWave's troughs are shallower)."""
        if self.spectrum == "table":
            return 4.0 * math.sqrt(0.5 * sum(c.amplitude ** 2 for c in self.table))
        if self.spectrum == "focused":
            return 2.0 * self.crest
        return float(self.hs)

    def design_period(self) -> float:
        """The period an irregular wave is sized by (s): Tp, or the period of a table's largest amplitude."""
        if self.spectrum == "table":
            return 1.0 / max(self.table, key=lambda c: c.amplitude).frequency
        return float(self.tp)


class TankSpec(_Strict):
    """The tank's length along x and its relaxation zones."""

    length: PosFloat | None = Field(
        1.0, description="Tank length in m from the inflow boundary (x = 0) to the outflow boundary or end wall. "
        "null: two relaxation zones and one wavelength (wave_tank); a beach's length always follows from its "
        "slope and a still-water tank needs one.")
    relaxation_length: PosFloat | None = Field(
        None, description="Length in m of each relaxation zone (R1 at the inflow, R2 at the outflow). "
        "null: one wavelength of the linear theory.")


class BeachSpec(_Strict):
    """A plane slope at the tank's far end (scene beach, or still_water with a slope)."""

    slope: Annotated[float, Field(gt=0.01, le=1.0, allow_inf_nan=False)] = Field(
        1.0 / 6.0, description="Slope of the beach, rise over run (1/6 is 1:6).")
    toe_distance: Annotated[float, Field(ge=0, allow_inf_nan=False)] = Field(
        1.0, description="Flat bottom in m between the end of R1 (x = 0 in still water) and the toe of the slope.")


class ResolutionSpec(_Strict):
    """The particle spacing and the kernel's smoothing length."""

    dx: Annotated[float, Field(gt=0.0005, le=1.0, allow_inf_nan=False)] = Field(
        0.02, description="Initial particle spacing dx0 in m. water_depth/dx must be at least 10 and "
        "wave.height/dx at least 2 (4 for accuracy).")
    h_over_dx: Annotated[float, Field(ge=1.0, le=2.0, allow_inf_nan=False)] = Field(
        1.2, description="Smoothing length h as a multiple of dx0.")


class ExperimentalSpec(_Strict):
    """Options kept from the method's development to reproduce its measurements (docs/method.md), not
    supported for use: a value other than the default is warned (CLI, API, summary.json's warnings)."""

    open_pressure: Literal["extrapolate", "theory", "orlanski_lagrangian"] | None = Field(
        None, description="A pressure rule of the open particles measured and set aside, in place of "
        "numerics.open_pressure: extrapolate extrapolates from the interpolation node at both ends (the "
        "inflow's floor corner diverged); theory imposes the wave theory at both (it reflects more); "
        "orlanski_lagrangian adds the open particles' advection to orlanski (it diverged at dx0 = 0.04 m). "
        "null: numerics.open_pressure.")
    open_creation: Literal["refill", "clone"] = Field(
        "refill", description="How an open zone gets new particles: refill (the default) fills the free lattice "
        "sites of its outer column (mass conserving); clone is the paper's rule, one particle a zone width "
        "further out per particle that enters the tank, which drains the zone (a 60 s paper-stokes run at "
        "dx0 = 0.02 m lost 7.7 % of its mass).")
    relaxation_outflow_steps_per_period: Annotated[float, Field(ge=4, le=1e6, allow_inf_nan=False)] | None = Field(
        None, description="R2's blend strength apart from R1's, as numerics.relaxation_steps_per_period. "
        "null: as relaxation_steps_per_period (each other setting measured trades amplitude error for phase "
        "error).")
    level_control_periods: Annotated[float, Field(ge=0.5, le=1000, allow_inf_nan=False)] | None = Field(
        None, description="Hold the tank's period-mean fluid mass at its still-water value with a uniform "
        "current at the inflow open boundary (a PI law), time constant this many wave periods; with the refill "
        "it raises the fluid zone by R1's depression. null: off.")
    ghost_tension: bool = Field(
        True, description="Whether a fluid-ghost pair's pressure force may pull (true: the method). false takes "
        "the pair's pressure sum as max(P_i + P_g, 0), so a wall only pushes; it let the shoreline film tear "
        "(paper-beach at dx0 = 0.02 m left the density band at 5.45 s).")


# numerics keys that case files wrote before the experimental section existed, read into it
MOVED_TO_EXPERIMENTAL = ("open_creation", "relaxation_outflow_steps_per_period", "level_control_periods",
                         "ghost_tension")
EXPERIMENTAL_PRESSURES = ("extrapolate", "theory", "orlanski_lagrangian")


class NumericsSpec(_Strict):
    """Numerical choices of the SPH scheme and of the boundaries. A null in a field that picks by scene takes
    the scene's value as the case is read, so the case as run (case.yaml) holds the value; docs/method.md
    gives the measurement behind each default. A case file written before numerics.experimental is read with
    the keys that moved there (open_creation, relaxation_outflow_steps_per_period, level_control_periods,
    ghost_tension, and open_pressure's values other than theory_inflow and orlanski) in their new place;
    lost_particles_allowed, replaced by lost_particles_fraction, only where it is null."""

    kernel: Literal["gaussian", "wendland"] = Field(
        "gaussian", description="Smoothing kernel: gaussian (cut at 3h) or wendland (Wendland C2, support 2h).")
    delta: Annotated[float, Field(ge=0, le=1, allow_inf_nan=False)] = Field(
        0.1, description="delta-SPH density diffusion coefficient (0 turns the diffusion off).")
    alpha: Annotated[float, Field(ge=0, le=1, allow_inf_nan=False)] = Field(
        0.001, description="Artificial viscosity coefficient (dimensionless).")
    cfl: Annotated[float, Field(gt=0, le=2.0, allow_inf_nan=False)] = Field(
        0.2, description="CFL number of the adaptive time step dt = cfl min(h/(c0+|u|), sqrt(h/|a|), h^2/nu).")
    sound_speed_factor: Annotated[float, Field(ge=1, le=100, allow_inf_nan=False)] = Field(
        10.0, description="Numerical sound speed c0 as a multiple of sqrt(g d); raised to 10 u_max where the "
        "expected flow speed needs it.")
    dt: PosFloat | None = Field(
        None, description="Fixed time step in s, at most 0.3 h/c0. null: the adaptive CFL step.")
    open_pressure: Literal["theory_inflow", "orlanski"] = Field(
        "theory_inflow", description="Pressure of the open (buffer) particles: theory_inflow takes the wave "
        "theory's pressure at the inflow and extrapolates from the interpolation node at the outflow; orlanski "
        "(the paper's closure) applies Orlanski's radiation condition to the deviation from the incident wave "
        "at both. experimental.open_pressure replaces it with a rule set aside.")
    refill_balance: bool | None = Field(
        None, description="Set the refill's block radius each wave period so that the inflow passes into the "
        "tank what the outflow takes out; false keeps it at 0.9 dx0. null: on where the tank has both an inflow "
        "and an outflow open zone, off on a beach.")
    no_penetration: bool | None = Field(
        None, description="Put a fluid particle that reaches a wall's line back on it and remove its velocity "
        "into the wall. null: on for scene beach, off elsewhere.")
    lost_particles_fraction: Annotated[float, Field(ge=0, le=0.1, allow_inf_nan=False)] | None = Field(
        None, description="Fraction of the mobile (fluid and open) particles that may leave the domain box over "
        "the run, deleted and counted as particles_lost; one more ends the run as escaped_domain. null: 0.001 "
        "on scene beach, 0 elsewhere.")
    density_excursion_acoustic: Annotated[float, Field(ge=0, le=1000, allow_inf_nan=False)] = Field(
        10.0, description="How long, in acoustic times h/c0, the fluid density may stay outside [0.8, 1.2] rho0 "
        "before the run stops as density_out_of_band; beyond [0.7, 1.3] rho0 it stops at once. 0: stop at the "
        "first step outside the band.")
    return_current: bool | None = Field(
        None, description="Add the return current -g H^2/(8 c d) (ramped as H^2) to the inflow's prescribed "
        "velocity and R1's target, to carry the wave's Stokes transport back out of a tank closed at the far end "
        "(it acts only there). null: on where the tank has an inflow open zone and no outflow (a beach), off "
        "elsewhere.")
    relaxation_steps_per_period: Annotated[float, Field(ge=4, le=1e6, allow_inf_nan=False)] | None = Field(
        300.0, description="The relaxation zones blend the velocity as strongly per unit time as this many "
        "literal blends per wave period, whatever dt is. null: one literal blend per time step (the paper's).")
    wall_slip: Literal["free_slip", "no_slip"] | None = Field(
        None, description="Wall ghosts' velocity in the viscous term: free_slip mirrors the normal component "
        "only; no_slip gives -u, which drags the fluid along the wall. null: no_slip on scene beach, free_slip "
        "elsewhere.")
    ghost_continuity: Literal["mirror", "wall"] | None = Field(
        None, description="Ghosts' velocity in the continuity equation: mirror (the method) their free-slip "
        "mirror velocity; wall the wall's own, zero, so a particle's density rises as it packs against the "
        "wall. null: wall on scene beach, mirror elsewhere.")
    ghost_dry_taper: Annotated[float, Field(ge=0, le=1, allow_inf_nan=False)] | None = Field(
        None, description="A ghost whose mirror point's Shepard sum s is below this value takes the mirror's "
        "pressure scaled by s / value (s is about 1 in the bulk, 0.5 at a flat free surface); 0 is the method. "
        "null: 0.5 on scene beach, 0 elsewhere.")
    experimental: ExperimentalSpec = Field(
        ExperimentalSpec(), description="Options set aside during the method's development, kept to reproduce "
        "its measurements; any value but the default is warned.")

    @classmethod
    def _migrate(cls, data: dict) -> dict:
        moved = [k for k in MOVED_TO_EXPERIMENTAL if k in data]
        if isinstance(data.get("open_pressure"), str) and data["open_pressure"] in EXPERIMENTAL_PRESSURES:
            moved.append("open_pressure")
        if "lost_particles_allowed" in data:
            if data["lost_particles_allowed"] is not None:
                raise ValueError("numerics.lost_particles_allowed: replaced by numerics.lost_particles_fraction, "
                                 "the fraction of the mobile particles that may leave the domain (e.g. 0.001)")
            data = {k: v for k, v in data.items() if k != "lost_particles_allowed"}  # null: the scene's default
        if not moved:
            return data
        exp = data.get("experimental")
        exp = exp.model_dump() if isinstance(exp, BaseModel) else {} if exp is None else exp
        if not isinstance(exp, dict):
            return data  # not a mapping: the field's own validation says so
        exp = dict(exp)
        for key in moved:
            if key in exp:
                raise ValueError(f"numerics.{key}: given twice, here and as numerics.experimental.{key}, "
                                 "its place now")
            exp[key] = data[key]
        return {**{k: v for k, v in data.items() if k not in moved}, "experimental": exp}

    @model_validator(mode="after")
    def _one_pressure_rule(self) -> "NumericsSpec":
        if self.experimental.open_pressure is not None and self.open_pressure != "theory_inflow":
            raise ValueError(f"numerics.experimental.open_pressure: replaces numerics.open_pressure, which is "
                             f"{self.open_pressure}; give one of them")
        return self

    @property
    def open_pressure_rule(self) -> str:
        """The open particles' pressure rule that runs: experimental.open_pressure where set."""
        return self.experimental.open_pressure or self.open_pressure


def open_zones(scene: str, boundary: str) -> tuple[bool, bool]:
    """(inflow, outflow): whether the tank has an open zone at x = 0 and at its far end."""
    inflow = scene != "still_water" and boundary in ("open_relaxation", "open_only")
    return inflow, inflow and scene == "wave_tank"


# what a null resolves to in these numerics fields on a beach and elsewhere (docs/method.md, "Walls on a
# beach"): the beach's wall model, the method's elsewhere
BEACH_WALLS = {"no_penetration": True, "wall_slip": "no_slip", "ghost_continuity": "wall", "ghost_dry_taper": 0.5}
METHOD_WALLS = {"no_penetration": False, "wall_slip": "free_slip", "ghost_continuity": "mirror",
                "ghost_dry_taper": 0.0}
BEACH_LOST_FRACTION = 0.001  # a lone run-up jet particle can skid over the slope's top end


def scene_defaults(scene: str, boundary: str) -> dict[str, Any]:
    """The value each nullable numerics field takes for a null in this scene and boundary."""
    inflow, outflow = open_zones(scene, boundary)
    beach = scene == "beach"
    return {**(BEACH_WALLS if beach else METHOD_WALLS),
            "refill_balance": inflow and outflow,
            "return_current": inflow and not outflow,
            "lost_particles_fraction": BEACH_LOST_FRACTION if beach else 0.0}


def _check_name(v: str) -> str:
    if not _NAME_RE.fullmatch(v):
        raise ValueError(
            "must be 1-64 characters of letters, digits, '_', '.', '-', starting with a letter or digit"
        )
    if ".." in v:
        raise ValueError("must not contain '..'")
    return v


class GaugeSpec(_Strict):
    """A wave gauge: the free-surface elevation eta(t) at one x."""

    name: str = Field(description="The gauge's name in gauges.nc and summary.json (letters, digits, '_', '.', '-').")
    x: FiniteFloat = Field(description="Position in m; must lie in the fluid zone, between the relaxation zones.")

    _name = field_validator("name")(classmethod(lambda cls, v: _check_name(v)))


class ProbeSpec(_Strict):
    """A pressure probe at one point under water."""

    name: str = Field(description="The probe's name in gauges.nc (letters, digits, '_', '.', '-').")
    x: FiniteFloat = Field(description="Position along the tank in m.")
    z: FiniteFloat = Field(description="Elevation in m, from -depth at the bottom to 0 at the still-water level.")

    _name = field_validator("name")(classmethod(lambda cls, v: _check_name(v)))


class OutputSpec(_Strict):
    """What the run records."""

    gauge_rate_hz: Annotated[float, Field(gt=0, le=10000, allow_inf_nan=False)] = Field(
        50.0, description="Sampling rate in Hz of the gauges, probes and fluid mass in gauges.nc.")


class AnalysisSpec(_Strict):
    """How summary.json's error metrics are computed."""

    window: tuple[FiniteFloat, FiniteFloat] | None = Field(
        None, description="[t0, t1] in s over which MAE_a, MAE_p and the wave heights are computed. null: from "
        "the end of the ramp plus the group-velocity travel from x = 0 to the gauge plus one period, to the end.")

    @field_validator("window")
    @classmethod
    def _ordered(cls, v):
        if v is not None and not (0 <= v[0] < v[1]):
            raise ValueError("must be [t0, t1] with 0 <= t0 < t1")
        return v


class CaseSpec(_Strict):
    """A whole case: the scene, its wave, resolution, numerics, duration and what to record."""

    name: str = Field("case", description="The case's name: the default output folder (runs/<name>) and a "
                      "label in the results (letters, digits, '_', '.', '-').")
    scene: Literal["still_water", "wave_tank", "beach"] = Field(
        "still_water", description="still_water: a closed tank at rest (with a slope if beach is given); "
        "wave_tank: a flat-bottomed tank with a wave boundary at each end; beach: a wave boundary at x = 0 and "
        "a plane slope at the far end.")
    water_depth: Annotated[float, Field(gt=0, le=100, allow_inf_nan=False)] = Field(
        0.5, description="Still-water depth d in m (at the toe on a beach).")
    wave: WaveSpec = Field(WaveSpec(), description="The generated wave.")
    tank: TankSpec = Field(TankSpec(), description="Tank length and relaxation zones.")
    beach: BeachSpec | None = Field(None, description="The slope; required for scene beach. null: no slope.")
    resolution: ResolutionSpec = Field(ResolutionSpec(), description="Particle spacing and smoothing length.")
    numerics: NumericsSpec = Field(NumericsSpec(), description="Numerical choices of the scheme and boundaries.")
    boundary: Literal["open_relaxation", "relaxation_only", "open_only"] = Field(
        "open_relaxation", description="The wave boundary: open_relaxation (open buffer particles and "
        "relaxation zones, the method), relaxation_only (relaxation zones in a closed tank) or open_only "
        "(open particles alone).")
    duration: Annotated[float, Field(gt=0, le=MAX_DURATION_S, allow_inf_nan=False)] = Field(
        3.0, description="Simulated time in s.")
    gauges: list[GaugeSpec] = Field(default_factory=list, max_length=64, description="Wave gauges, at most 64.")
    probes: list[ProbeSpec] = Field(default_factory=list, max_length=64, description="Pressure probes, at most 64.")
    output: OutputSpec = Field(OutputSpec(), description="Sampling of the recorded series.")
    analysis: AnalysisSpec = Field(AnalysisSpec(), description="The error metrics' time window.")
    allow_outside_validity: bool = Field(
        False, description="Run an airy or stokes2 wave past its Ursell validity limit, with a warning, instead "
        "of refusing it (breaking waves are always refused).")

    _name = field_validator("name")(classmethod(lambda cls, v: _check_name(v)))

    @model_validator(mode="after")
    def _physics(self) -> "CaseSpec":
        self._resolve_scene_defaults()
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
            if self.wave.irregular:
                _check_irregular(self.wave, d)
            else:
                try:
                    theory = resolve_theory(self.wave.theory, H, self.wave.period, d)
                    check_wave(H, self.wave.period, d, theory, self.allow_outside_validity)
                except ValueError as e:
                    raise ValueError(f"wave: {e}") from None
        if self.scene == "beach" and self.wave.irregular:
            raise ValueError("wave.theory: an irregular wave runs in scene wave_tank; a beach's run-up and shoaling "
                             "analysis is a regular wave's")
        if self.scene == "beach" and self.beach is None:
            raise ValueError("beach: required for scene 'beach' (e.g. {slope: 0.1667, toe_distance: 1.0})")
        if self.scene == "beach" and self.boundary == "relaxation_only":
            raise ValueError("boundary: a beach scene needs an open inflow; use open_relaxation or open_only")
        if self.scene == "still_water" and (self.tank.length is None):
            raise ValueError("tank.length: a still-water tank needs a length in m")
        lay = layout(self)
        if self.scene != "still_water" and self.wave.irregular and self.wave.spectrum == "focused":
            _check_focus(self, lay)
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

    def _resolve_scene_defaults(self) -> None:
        """Replace the nulls of the numerics fields that pick by scene with the scene's values, once, as the
        spec is built: the spec (case.yaml, the store's key) then says what runs, and a case that gives those
        values explicitly is the same case."""
        num = self.numerics
        fill = {k: v for k, v in scene_defaults(self.scene, self.boundary).items() if getattr(num, k) is None}
        if fill:  # validated like a given value; set past the frozen model's guard, as it is being built
            object.__setattr__(self, "numerics", type(num).model_validate({**num.model_dump(), **fill}))


def _check_irregular(w: WaveSpec, depth: float) -> None:
    """Refuse a sea that breaks at its peak (Miche at Tp, engine.waves.irregular.check_sea), naming the
    field that sets its height: wave.hs, wave.crest (2 crest) or wave.table (its Hs)."""
    name = {"table": "table", "focused": "crest"}.get(w.spectrum, "hs")
    try:
        check_sea(w.height, w.period, depth)
    except ValueError as e:
        what = {"table": "the table's Hs", "crest": "2 crest"}.get(name)
        raise ValueError(f"wave.{name}: {str(e).removeprefix('hs: ')}" + (f" (with Hs = {what})" if what else "")) \
            from None


def focus_earliest(spec: CaseSpec) -> float:
    """The earliest focus_t (s) of a focused group: the ramp, the travel from x = 0 to focus_x at the peak's
    group velocity, and one Tp, so the group's energetic part leaves the boundary at full height."""
    w = spec.wave
    return w.ramp_periods * w.period + max(w.focus_x, 0.0) / group_velocity(w.period, spec.water_depth) + w.period


def _check_focus(spec: CaseSpec, lay: "Layout") -> None:
    w = spec.wave
    if not (lay.fluid_x0 - 1e-9 <= w.focus_x <= lay.fluid_x1 + 1e-9):
        raise ValueError(f"wave.focus_x: {w.focus_x} m is outside the fluid zone [{lay.fluid_x0:.4g}, "
                         f"{lay.fluid_x1:.4g}] m")
    t_min = focus_earliest(spec)
    if w.focus_t < t_min:
        raise ValueError(f"wave.focus_t: {w.focus_t} s is before {t_min:.3f} s, the ramp plus the peak's "
                         f"travel to focus_x plus one Tp")


MIN_ANALYSED_PERIODS = 2  # the analysis needs this many wave periods in a gauge's window for a result
WARN_ANALYSED_PERIODS = 4  # fewer than this many in the window is warned at submission


def analysis_start(spec: CaseSpec, x_gauge: float) -> float:
    """When a gauge's analysis window opens (s): after the ramp, the travel from the open boundary (x = 0,
    where R1 imposes the theory fully) at the group velocity, and one more period."""
    T = spec.wave.period
    return spec.wave.ramp_periods * T + max(x_gauge, 0.0) / group_velocity(T, spec.water_depth) + T


def window_warning(spec: CaseSpec) -> str | None:
    """A wave case whose duration leaves fewer than WARN_ANALYSED_PERIODS periods in the analysis window of
    its farthest gauge: the warning names the shortest duration that gives a result at every gauge."""
    if spec.scene == "still_water" or not spec.gauges or spec.analysis.window is not None:
        return None
    T = spec.wave.period
    x_far = max(g.x for g in spec.gauges)
    t0 = analysis_start(spec, x_far)
    periods = (spec.duration - t0) / T
    if periods >= WARN_ANALYSED_PERIODS:
        return None
    far = max(spec.gauges, key=lambda g: g.x).name
    return (f"duration: {spec.duration:g} s leaves {max(periods, 0.0):.1f} wave periods in the analysis window of "
            f"gauge '{far}' (it opens at {t0:.2f} s); {t0 + MIN_ANALYSED_PERIODS * T:.2f} s is the shortest "
            f"duration that gives a result there, {t0 + WARN_ANALYSED_PERIODS * T:.2f} s gives "
            f"{WARN_ANALYSED_PERIODS} periods")


def experimental_warnings(spec: CaseSpec) -> list[str]:
    """One line for each numerics.experimental option the case sets to another value than its default."""
    exp = spec.numerics.experimental
    out = []
    for name, info in type(exp).model_fields.items():
        value = getattr(exp, name)
        if value != info.default:
            out.append(f"numerics.experimental.{name}: {json.dumps(value)} is an experimental setting, not "
                       "supported (docs/method.md gives what it was measured to do)")
    return out


def case_warnings(spec: CaseSpec) -> list[str]:
    """Accepted but doubtful settings, recorded in summary.json."""
    out = experimental_warnings(spec)
    if (short := window_warning(spec)) is not None:
        out.append(short)
    if spec.scene != "still_water":
        ratio = spec.wave.height / spec.resolution.dx
        if ratio < GOOD_HEIGHT_OVER_DX:
            out.append(f"wave.height/dx = {ratio:.1f} < {GOOD_HEIGHT_OVER_DX:g}: coarse, expect a large amplitude error")
        w = spec.wave
        if not w.irregular:
            out += check_wave(w.height, w.period, spec.water_depth,
                              resolve_theory(w.theory, w.height, w.period, spec.water_depth),
                              spec.allow_outside_validity)
    return out


SEA_MAX_HEIGHT_OVER_HS = 2.0
"""The largest wave of a sea over Hs, for its flow speed: Rayleigh-distributed heights give a most probable
maximum of sqrt(ln N / 2) Hs over N waves (Longuet-Higgins 1952), 1.86 for N = 1000, rounded up."""


def expected_max_speed(spec: CaseSpec) -> float:
    """The largest flow speed the scene should see (m/s), for the c0 >= 10 u_max rule."""
    if spec.scene == "still_water":
        return 0.0
    d, H, T = spec.water_depth, spec.wave.height, spec.wave.period
    if spec.wave.irregular and spec.wave.spectrum != "focused":
        H *= SEA_MAX_HEIGHT_OVER_HS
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
    inflow_open, _ = open_zones(spec.scene, spec.boundary)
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
