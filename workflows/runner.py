"""`run_case(spec, out_dir)`: one case to gauges.nc, summary.json and case.yaml (a plain function Dask submits)."""

from __future__ import annotations

import datetime as _dt
import json
import math
import platform
import time
from pathlib import Path
from typing import Callable

import numpy as np

import engine
from engine.case import CaseSpec, case_warnings, resolve_case
from engine.simulation import Simulation
from validation.analysis import analyse, reference_series, reflection_gauges
from validation.sea import MF_GAUGES, gauge_spectra, is_group, is_sea, mf_gauges
from workflows import checkpoints, fault_injection
from workflows.netcdf import gauges_dataset, write_atomic_bytes, write_netcdf_atomic
from workflows.specs import to_yaml

SUMMARY_KEYS = ("status", "particles", "steps", "wall_time_s", "particle_steps_per_s", "dx", "c0", "dt_mean",
                "water_level_drift_m")


def versions() -> dict:
    import numba
    import xarray

    return {"wavetank": engine.__version__, "numpy": np.__version__, "numba": numba.__version__,
            "xarray": xarray.__version__, "python": platform.python_version()}


ANALYSIS_GAUGES = ("kr_a", "kr_b", *MF_GAUGES)


def with_analysis_gauges(spec: CaseSpec) -> CaseSpec:
    """Add the reflection gauges a wave case needs when it has none: the pair kr_a, kr_b (Goda-Suzuki) of a
    regular wave, the three mf_a, mf_b, mf_c (Mansard-Funke) of a random or tabled sea; a focused group
    needs none."""
    names = {g.name for g in spec.gauges}
    if is_sea(spec):
        add = [] if is_group(spec) or names & set(MF_GAUGES) else mf_gauges(spec)
    else:
        pairs = reflection_gauges(spec)
        add = [] if not pairs or {"kr_a", "kr_b"} <= names else list(zip(("kr_a", "kr_b"), pairs[0]))
    if not add:
        return spec
    data = spec.model_dump(mode="json")
    data["gauges"] = data["gauges"] + [{"name": n, "x": round(x, 6)} for n, x in add]
    return resolve_case(data)


def case_as_asked(spec: CaseSpec) -> CaseSpec:
    """The inverse of with_analysis_gauges: the case without the reflection gauges when they are
    exactly the ones it adds (a case as run, from its case.yaml, back to the case as asked for)."""
    data = spec.model_dump(mode="json")
    data["gauges"] = [g for g in data["gauges"] if g["name"] not in ANALYSIS_GAUGES]
    asked = resolve_case(data)
    return asked if with_analysis_gauges(asked).model_dump() == spec.model_dump() else spec


def _clean(v):
    if isinstance(v, dict):
        return {k: _clean(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_clean(x) for x in v]
    if isinstance(v, (np.floating, float)):
        return None if not math.isfinite(float(v)) else float(v)
    if isinstance(v, np.integer):
        return int(v)
    return v


def run_case(spec: CaseSpec, out_dir: str | Path, progress: Callable[[dict], None] | None = None,
             should_stop: Callable[[], bool] | None = None, snapshots: bool = False,
             checkpoint_every_s: float | None = None, resume: bool = True,
             checkpoint_dir: str | Path | None = None, restart_from: str | Path | None = None,
             keep_final: bool = False) -> dict:
    """Run one case and write its three files into out_dir (created); returns the summary dict.

    checkpoint_every_s: write the particle state to <checkpoint_dir>/checkpoint.npz (default: out_dir) every
    so many simulated seconds (workflows.checkpoints); resume: continue from a checkpoint found there. A beach
    run's run-up and noise records travel in the checkpoint (Simulation.add_record), and so do the names of
    the snapshot files written so far (VTK series, picture snapshots kept as files), so runs with snapshots
    resume too. The checkpoint is removed once the files of a completed run are written; a cancelled or
    diverged run keeps it, so that its last state can be examined or the case resumed (a diverged run
    resumed as it is diverges again; a changed case does not resume, `checkpoints.resume`).
    restart_from: a checkpoint (file or directory) of this case with another time stepping or duration
    (engine.checkpoint.RESTART_FIELDS: a fixed dt that broke the stability bound, continued with the CFL
    step) to start from when checkpoint_dir holds no checkpoint of this case to resume;
    checkpoints.RestartError when it does not fit. Reported as summary["checkpoints"]["restarts"].
    keep_final: a completed run also writes its end state to <checkpoint_dir>/final.npz (named in
    summary["checkpoints"]["final"]), so that a later run_case of the same case with a longer duration and
    restart_from=<that directory> goes on from it instead of from t = 0; ValueError when the run cannot be
    checkpointed (an observer keeps data outside a record). When final.npz cannot be written (a full disk),
    the run's files are written all the same, the reason is summary["checkpoints"]["final_error"], and the
    last periodic checkpoint is kept.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    spec = with_analysis_gauges(spec)
    started = _dt.datetime.now(_dt.timezone.utc).replace(microsecond=0)
    wall0 = time.perf_counter()
    sim = Simulation(spec, progress=progress, should_stop=should_stop)
    beach_rec = None
    if spec.beach is not None or snapshots:
        from workflows.beach_observers import attach_beach_observers

        beach_rec = attach_beach_observers(sim, spec, snapshots=snapshots, out_dir=out / "snapshots")
    ckpt_dir = Path(checkpoint_dir) if checkpoint_dir is not None else out
    # a checkpoint must hold all the run collects: observers keeping their data in records (the beach's
    # run-up and noise) allow one; snapshot files do not
    resumable = sim.resumable
    if keep_final and not resumable:
        raise ValueError("keep_final: this run cannot keep its end state: an observer keeps data outside a record")
    resumed_from = checkpoints.resume(sim, ckpt_dir) if resume and resumable else None
    if restart_from is not None and resumed_from is None:
        if not resumable:
            raise checkpoints.RestartError("this run cannot restart from a checkpoint: an observer keeps data "
                                           "outside a record")
        checkpoints.restart(sim, restart_from)
    ckpt = checkpoints.attach(sim, ckpt_dir, checkpoint_every_s) if checkpoint_every_s and resumable else None
    fault_injection.attach(sim, spec.name, out)  # the tests' kills and holds at a simulated time, if asked for
    setup_s = time.perf_counter() - wall0
    res = sim.run()
    metrics = analyse(spec, res.times, res.eta, res.mass)
    if beach_rec is not None:
        from validation.beach import beach_metrics
        from workflows.beach_observers import write_beach_outputs

        metrics.update(beach_metrics(spec, beach_rec, res.times, res.eta))
        metrics["snapshot_files"] = [str(Path(f).relative_to(out)) for f in write_beach_outputs(beach_rec, spec, out)]
    final, final_error = None, None
    if keep_final and res.status == "completed":
        try:
            final = checkpoints.write_final(sim, ckpt_dir)
        except OSError as e:  # the run's own files still get written, and the checkpoint is kept
            msg, where = str(e.strerror or e), str(checkpoints.final_path(ckpt_dir))
            final_error = msg if where in msg else f"{where}: {msg}"
    eta_ref = reference_series(spec, res.times)
    summary = {
        "case": spec.name,
        "status": res.status,
        "reason_code": res.reason_code,
        "reason": res.reason,
        "particles": res.particles,
        "particles_max": int(res.n_particles.max()) if res.n_particles.size else res.particles,
        "steps": res.steps,
        "t_end": res.t_end,
        "wall_time_s": res.wall_time_s,
        "setup_time_s": setup_s,
        "particle_steps_per_s": res.particle_steps / res.wall_time_s if res.wall_time_s > 0 else None,
        "dx": res.dx,
        "h": res.h,
        "c0": res.c0,
        "nu": res.nu,
        "dt_mean": res.dt_mean,
        **metrics,
        "warnings": case_warnings(spec),
        "timings_s": res.timings,
        "density_excursions": res.extra.get("density_excursions"),
        "boundary": {k: v for k, v in res.extra.items() if k != "density_excursions"},
        **({"checkpoints": {**(ckpt.report() if ckpt else {}), "resumed_from_t": resumed_from,
                            **({"restarts": sim.restarts} if sim.restarts else {}),
                            **({"final": str(final)} if final is not None else {}),
                            **({"final_error": final_error} if final_error is not None else {})}}
           if ckpt is not None or resumed_from is not None or sim.restarts or final or final_error else {}),
        "started_at": started.isoformat(),
        "versions": versions(),
    }
    summary = _clean(summary)
    ds = gauges_dataset(spec, res.times, res.eta, eta_ref, res.pressure, started.isoformat(), summary["versions"],
                        mass=res.mass, particles=res.n_particles, spectra=gauge_spectra(spec, res.times, res.eta))
    write_netcdf_atomic(ds, out / "gauges.nc")
    write_atomic_bytes(out / "case.yaml", to_yaml(spec).encode())
    write_atomic_bytes(out / "summary.json", (json.dumps(summary, indent=2) + "\n").encode())
    if (ckpt is not None or resumed_from is not None or sim.restarts) and res.status == "completed" \
            and final_error is None:
        checkpoints.remove_checkpoint(ckpt_dir)
    return summary
