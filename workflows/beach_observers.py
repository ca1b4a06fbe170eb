"""Observers of a beach run: run-up, pressure-noise samples and particle snapshots.

    rec = attach_beach_observers(sim, spec, snapshots=True, out_dir=out / "snapshots")
    res = sim.run()
    files = write_beach_outputs(rec, spec, out)           # runup.csv, pressure PNG, VTK series
    summary.update(beach_metrics(spec, rec, res.times, res.eta))

All observers only read the simulation (sim.add_observer schedules, from
t = 0 on simulated time; the step is shortened so each lands on its time):
- `beach_runup` every 1/50 s: engine.diagnostics.runup on the slope (scenes
  with a slope only);
- `beach_noise_<k>` once each at validation.beach.noise_times(spec): the
  pressure-noise statistics of the band at R1's edge, from a snapshot;
- `beach_figure_<k>` once each at three instants evenly spread over the last
  third of the run: snapshots (ghosts included) kept for the pressure picture
  (only with snapshots=True);
- `beach_vtk` every vtk_interval_s (default T/2, still water: duration/10),
  only with snapshots=True: a VTK .vtu file per instant, written at once into
  out_dir (nothing accumulates in memory).

A checkpoint carries the record (run-up, noise samples, and the names of the
snapshot files written so far; each picture snapshot is also kept as
figure_<k>.npz), so a run with snapshots resumes as one without does.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

from engine.case import CaseSpec, layout
from engine.diagnostics.runup import runup_of, slope_geometry
from engine.diagnostics.snapshot import take_snapshot
from validation.beach import RUNUP_CSV_COLUMNS, BeachRecord, noise_band, noise_times, pressure_noise
from workflows.snapshots import (SERIES_NAME, VTK_SUFFIX, load_snapshot, pressure_figure, save_snapshot, write_vtk,
                                 write_vtk_series)

RUNUP_INTERVAL_S = 1.0 / 50.0


def figure_times(spec: CaseSpec, n: int = 3) -> list[float]:
    """n instants evenly spread over the last third of the run (centres of n equal slices), 0.01 s rounded."""
    D = spec.duration
    return [round(D * (2.0 / 3.0) + (k + 0.5) * D / (3.0 * n), 2) for k in range(n)]


def default_vtk_interval(spec: CaseSpec) -> float:
    return spec.wave.period / 2 if spec.scene != "still_water" else spec.duration / 10


def _once(name: str, t_at: float, fn, done: set):
    """An observer body for add_observer(name, t_at, ...): the schedule is due at 0, t_at, 2 t_at ...;
    this acts only at the first due time at or after t_at (callers keep t_at > duration / 2). `done`
    (the record's) holds the names that have acted, so a resumed run does not act twice."""

    def run(sim) -> None:
        if name in done or sim.t < t_at - 1e-9 * max(t_at, 1.0):
            return
        done.add(name)
        fn(sim)

    return run


def attach_beach_observers(sim, spec: CaseSpec, *, snapshots: bool = False, out_dir: str | Path | None = None,
                           vtk_interval_s: float | None = None,
                           runup_interval_s: float = RUNUP_INTERVAL_S) -> BeachRecord:
    """Add the beach observers to sim; returns the BeachRecord they fill (also set as sim.beach_record).

    snapshots: also keep the three picture snapshots and write VTK files every
    vtk_interval_s into out_dir (required then). A scene without a slope gets
    no run-up observer; the pressure-noise band is validation.beach.noise_band.
    """
    lay = layout(spec)
    band = noise_band(spec)
    rec = BeachRecord(band=band)
    H = spec.wave.height
    if lay.toe_x is not None:
        geom = slope_geometry(lay)
        sim.add_observer("beach_runup", runup_interval_s, lambda s: rec.add_runup(s.t, runup_of(s, geom)),
                         record="beach")

    def noise(s) -> None:
        snap = take_snapshot(s.P, s.t)
        rec.noise.append(pressure_noise(snap, band, s.scene.dx, H, rho0=s.rho0, g=s.gravity, spec=spec))

    for k, t_k in enumerate(noise_times(spec)):
        sim.add_observer(f"beach_noise_{k}", t_k, _once(f"beach_noise_{k}", t_k, noise, rec.done), record="beach")

    if snapshots:
        if out_dir is None:
            raise ValueError("attach_beach_observers: snapshots=True needs out_dir")
        vtk_dir = Path(out_dir)
        vtk_dir.mkdir(parents=True, exist_ok=True)

        # files are named by their place in rec.vtk_series, which travels in a checkpoint: a resumed
        # run goes on numbering (and rewrites what a killed process wrote after its last checkpoint)
        def vtk(s) -> None:
            snap = take_snapshot(s.P, s.t, include_ghosts=True)
            p = write_vtk(snap, vtk_dir / f"particles_{len(rec.vtk_series):05d}{VTK_SUFFIX}")
            rec.vtk_series.append((p.name, s.t))
            rec.files.append(str(p))
            write_vtk_series(rec.vtk_series, vtk_dir / SERIES_NAME)

        def figure(k: int):
            def take(s) -> None:
                snap = take_snapshot(s.P, s.t, include_ghosts=True)
                rec.figure_snapshots.append(snap)
                p = save_snapshot(snap, vtk_dir / f"figure_{k}.npz")
                rec.figure_files.append(str(p))
                rec.files.append(str(p))
                vtk(s)

            return take

        interval = vtk_interval_s if vtk_interval_s is not None else default_vtk_interval(spec)
        if not (interval > 0 and math.isfinite(interval)):
            raise ValueError(f"vtk_interval_s must be a positive number of seconds, got {interval!r}")
        sim.add_observer("beach_vtk", interval, vtk, record="beach")
        for k, t_k in enumerate(figure_times(spec)):
            sim.add_observer(f"beach_figure_{k}", t_k, _once(f"beach_figure_{k}", t_k, figure(k), rec.done),
                             record="beach")
    # what the observers collect travels in checkpoints: the run-up series and noise samples, and of the
    # snapshots the names of the files already written (the files stay on disk)
    sim.add_record("beach", rec.state, rec.load_state)
    sim.beach_record = rec
    return rec


def write_runup_csv(rec: BeachRecord, path: str | Path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    a = rec.arrays()
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow([RUNUP_CSV_COLUMNS[k] for k in BeachRecord.SERIES])
        for i in range(a["runup_t"].size):
            w.writerow([f"{a['runup_t'][i]:.4f}"] + [f"{a[k][i]:.6g}" for k in BeachRecord.SERIES[1:-1]]
                       + [int(a["n_below"][i])])
    return path


def write_beach_outputs(rec: BeachRecord, spec: CaseSpec, out_dir: str | Path) -> list[str]:
    """After the run: runup.csv (if there is a run-up series) in out_dir, and the pressure picture
    snapshots/pressure.png (if picture snapshots were kept). Returns the paths written, the
    VTK files of the run included."""
    out = Path(out_dir)
    snap_dir = out / "snapshots"
    # the snapshot files are out_dir/snapshots/<name> (run_case's out_dir / "snapshots"); the record keeps the
    # paths as the run that wrote each file named them, which a run resumed from another working directory
    # (or with OUT given another way) cannot open, so they are found by name here
    files = [str(snap_dir / Path(f).name) for f in rec.files]
    if rec.runup_t:
        files.append(str(write_runup_csv(rec, out / "runup.csv")))
    if rec.vtk_series and any(f.endswith(VTK_SUFFIX) for f in files):  # as the run's record has it, not
        write_vtk_series(rec.vtk_series, snap_dir / SERIES_NAME)  # as a killed process left it
    if len(rec.figure_snapshots) < len(rec.figure_files):  # a resumed run: earlier instants from their files
        rec.figure_snapshots = [load_snapshot(snap_dir / Path(p).name) for p in rec.figure_files]
    if rec.figure_snapshots:
        lay = layout(spec)
        x_lo = lay.fluid_x0 - (lay.wavelength or 0.0) / 2 if lay.relaxation_length > 0 else lay.x_min
        x_range = (max(x_lo, lay.x_min), lay.length)
        z_top = lay.beach_top_z if lay.beach_top_z is not None else 0.3 * spec.water_depth
        z_range = (-spec.water_depth - 0.05, z_top + 0.05)
        png = pressure_figure(rec.figure_snapshots, out / "snapshots" / "pressure.png", x_range=x_range,
                              z_range=z_range, title=f"{spec.name}: particles coloured by pressure")
        files.append(str(png))
    return files
