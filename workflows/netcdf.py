"""The gauges file: CF-1.8 discrete-sampling-geometry time series (references.md, NetCDF conventions)."""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path

import numpy as np
import xarray as xr

from engine.case import CaseSpec


def gauges_dataset(spec: CaseSpec, times, eta, eta_ref, pressure, run_start_iso: str, versions: dict,
                   mass=None, particles=None, spectra=None) -> xr.Dataset:
    """The gauges (eta, eta_ref), the probes (pressure) and, when given, the tank's fluid mass and the
    particle count at each sample time (`fluid_mass`, `particles`), so the mass change can be
    recomputed and plotted from the file alone; an irregular sea's gauge spectra and target density
    (`spectrum`, `spectrum_target`, on `frequency`) from validation.sea.gauge_spectra."""
    g_names = [g.name for g in spec.gauges]
    p_names = [p.name for p in spec.probes]
    series = {}
    if mass is not None:
        series["fluid_mass"] = ("time", np.asarray(mass, dtype=np.float64).reshape(len(times)), {
            "units": "kg m-1", "long_name": "fluid mass in the tank (0 <= x <= length) per unit width"})
    if particles is not None:
        series["particles"] = ("time", np.asarray(particles, dtype=np.int32).reshape(len(times)), {
            "units": "1",
            "long_name": "particles in the simulation (wall ghosts and open particles included, as summary.json counts them)"})
    spectral = {}
    if spectra is not None:
        spectral = {
            "spectrum": (("frequency", "gauge"), np.asarray(spectra["S"], dtype=np.float64), {
                "units": "m2 s", "coordinates": "x",
                "long_name": "Welch spectral density of the free-surface elevation over the gauge's analysis "
                             "window (missing where the window is shorter than two peak periods)"}),
            "spectrum_target": ("frequency", np.asarray(spectra["S_target"], dtype=np.float64), {
                "units": "m2 s", "long_name": "target spectral density of the generated sea"}),
        }
    ds = xr.Dataset(
        data_vars={
            **spectral,
            "eta": (("time", "gauge"), np.asarray(eta, dtype=np.float64).reshape(len(times), len(g_names)), {
                "units": "m", "long_name": "free-surface elevation above still water level",
                "standard_name": "sea_surface_height_above_mean_sea_level", "coordinates": "x"}),
            "eta_ref": (("time", "gauge"), np.asarray(eta_ref, dtype=np.float64).reshape(len(times), len(g_names)), {
                "units": "m", "long_name": "incident wave elevation from wave theory (reference)"}),
            "pressure": (("time", "probe"), np.asarray(pressure, dtype=np.float64).reshape(len(times), len(p_names)), {
                "units": "Pa", "long_name": "water pressure at probe (gauge pressure, hydrostatic included)",
                "standard_name": "sea_water_pressure_due_to_sea_water", "coordinates": "probe_x probe_z"}),
            **series,
        },
        coords={
            "time": ("time", np.asarray(times, dtype=np.float64), {
                "units": f"seconds since {run_start_iso}", "calendar": "standard", "standard_name": "time",
                "long_name": "simulated time since the start of the run", "axis": "T"}),
            "gauge": ("gauge", np.array(g_names, dtype=object), {"cf_role": "timeseries_id", "long_name": "wave gauge name"}),
            "probe": ("probe", np.array(p_names, dtype=object), {"long_name": "pressure probe name"}),
            **({"frequency": ("frequency", np.asarray(spectra["f"], dtype=np.float64), {
                "units": "Hz", "long_name": "frequency of the spectral estimate"})} if spectra is not None else {}),
            "x": ("gauge", np.array([g.x for g in spec.gauges], dtype=np.float64), {
                "units": "m", "long_name": "gauge position from the inflow boundary", "axis": "X"}),
            "probe_x": ("probe", np.array([p.x for p in spec.probes], dtype=np.float64), {"units": "m", "long_name": "probe x"}),
            "probe_z": ("probe", np.array([p.z for p in spec.probes], dtype=np.float64), {
                "units": "m", "long_name": "probe height above still water level", "positive": "up"}),
        },
        attrs={
            "Conventions": "CF-1.8", "featureType": "timeSeries", "title": f"wavetank gauges: {spec.name}",
            "source": "wavetank delta-SPH numerical wave tank", "case": json.dumps(spec.model_dump(mode="json")),
            "versions": json.dumps(versions),
            "history": f"{run_start_iso} wavetank {versions.get('wavetank', '')}: run of case {spec.name}".strip(),
        },
    )
    return ds


def write_atomic_bytes(path: Path, data: bytes) -> None:
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        os.fchmod(fd, 0o644)  # mkstemp makes 0600; results are meant to be shared
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_netcdf_atomic(ds: xr.Dataset, path: Path) -> None:
    """ds to path in one step (a temporary file renamed over it). Coordinates get no _FillValue (CF 2.5.1:
    a coordinate has no missing values)."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    os.close(fd)
    encoding = {name: {"_FillValue": None} for name, c in ds.coords.items() if c.dtype.kind in "fc"}
    try:
        ds.to_netcdf(tmp, engine="netcdf4", encoding=encoding)
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
