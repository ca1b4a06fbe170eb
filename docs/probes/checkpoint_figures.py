"""The figures a beach run would report, read from its checkpoint while it still runs (docs/beach.md, session 25).

A reading aid kept with the docs, outside the four packages, like wall_layer.py beside it:

    python docs/probes/checkpoint_figures.py RUN [FLOOR]

RUN holds checkpoint.npz (a `validation.run_long` beach run without --snapshots: its run-up and noise records
travel in the checkpoint), or RUN is a .npz itself (a run's final.npz reads as the finished run's figures). The
script builds the checkpoint's own case, loads the state into it as a resume would, and applies the analysis of a
finished run (validation.analysis.analyse and validation.beach.beach_metrics) to the series so far: the steady
windows end at the checkpoint's time instead of at the case's duration, so the figures are those of a shorter run
of the same case. Nothing is written and nothing is stepped. FLOOR: the still-water figure of
`boundary_pressure_noise` to report the noise against.
"""
import json
import sys

import numpy as np

from engine.case import CaseSpec
from engine.checkpoint import check_compatible, load_state
from engine.simulation import Simulation
from validation.analysis import analyse
from validation.beach import beach_metrics
from workflows.beach_observers import attach_beach_observers
from workflows.checkpoints import checkpoint_path, read_checkpoint

KEYS = ("runup_m", "runup_hunt_m", "runup_ratio", "runup_connected_ratio", "runup_maxima_m",
        "wave_height_G1_m", "shoaling_G1_m", "wave_height_G1_ratio", "wave_height_G1_incident_ratio",
        "wave_height_G1_window_s", "wave_height_G2_ratio", "reflection_coefficient", "water_level_drift_m",
        "water_level_drift_net_m", "boundary_pressure_noise", "boundary_pressure_noise_hf",
        "boundary_pressure_noise_floor", "slope_particles_behind")


def main(run: str, floor: float | None = None) -> dict:
    state = read_checkpoint(run if run.endswith(".npz") else checkpoint_path(run))
    if state is None:
        raise SystemExit(f"{run}: no readable checkpoint")
    spec = CaseSpec.model_validate_json(str(np.asarray(state["case"]).item()))
    sim = Simulation(spec)
    rec = attach_beach_observers(sim, spec)
    check_compatible(sim, state)
    load_state(sim, state)
    s = sim._samples
    times = np.array(s["t"])
    eta = np.array(s["eta"]).reshape(times.size, -1)
    figures = analyse(spec, times, eta, np.array(s["mass"]))
    figures.update(beach_metrics(spec, rec, times, eta, floor=floor))
    out = {"t": sim.t, "steps": sim.steps, "particles": sim.P.n, "duration": spec.duration,
           **{k: figures.get(k) for k in KEYS}}
    print(json.dumps(out, indent=1, default=float))
    return out


if __name__ == "__main__":
    main(sys.argv[1], float(sys.argv[2]) if len(sys.argv) > 2 else None)
