"""Checkpoints of a running `Simulation`: everything needed to resume it exactly, as plain arrays.

    state = state_dict(sim)          # dict[str, np.ndarray | int | float | bool | str]
    ...                              # the caller writes it (workflows/checkpoints.py: atomic .npz)
    sim2 = Simulation(spec)          # a fresh simulation of the same case, same observers
    load_state(sim2, state)
    sim2.run()                       # continues from state["t"] to the case's duration

Pure: no file I/O here. Every value is a NumPy array or a Python scalar, so `np.savez` stores a state as is.

"Exactly" means bit for bit: the resumed run takes the same steps with the same operands as the uninterrupted
one, so its gauges agree to the last digit (tests/test_checkpoint.py). That needs more than the particle
fields: the Verlet lists are rebuilt only when some particle has moved skin/2, so between rebuilds the
lists (and the cell binning that gauges and open-zone nodes search) are those of an earlier time, and the
order of neighbours fixes the order of every floating-point sum. A state therefore also holds
the neighbour lists (`nlist`, `mlist`), the cell binning, the row blocks of the pair passes (`bounds`, set
at each rebuild from the thread count) and the rebuild flag. Scratch arrays that are particle fields (rates,
predictor copies) travel with the fields; the pair cache and the per-block buffers, refilled by every
evaluation, are only reallocated.

A state also names the engine version and the resolved case; `load_state` refuses a state of another. The case
is compared as this engine's spec model reads it (`saved_case`), so an option added since, at its default, is
no difference.

Schedules: the sampler's and each observer's next time are restored by name. An observer shortens steps to
land on its times, so a state saved with an observer the fresh simulation lacks would not resume exactly:
`load_state` refuses it (ValueError). Checkpointers (`Checkpointer`, `Simulation.add_checkpointer`) never
shorten a step and are realigned to the first multiple of their interval after the state's time.
What observers collect outside the engine travels as records (`Simulation.add_record`: `record.<name>.<key>`);
a state without a record the fresh simulation registers is refused.
"""

from __future__ import annotations

import json
import math
import time
from typing import Callable

import numpy as np

FORMAT_VERSION = 1
SAMPLE_KEYS = ("t", "eta", "p", "mass", "n", "umax")
# What a restart (`load_state(..., restart=True)`) may change in the case: the time stepping and how long the
# run goes on. Nothing else: the scene, the wave and the physics are those the state was computed with.
RESTART_FIELDS = ("numerics.dt", "numerics.cfl", "duration")


class Checkpointer:
    """Calls fn(sim) at the first step end at or after each multiple of interval_s (never at t = 0).

    Unlike an observer it does not shorten the step to land on its time: a run with a checkpointer takes
    exactly the steps of the same run without one, so checkpointing changes no result.
    """

    def __init__(self, interval_s: float, fn: Callable, t: float = 0.0):
        if not (interval_s > 0 and math.isfinite(interval_s)):
            raise ValueError(f"checkpoint interval must be a positive number of seconds, got {interval_s!r}")
        self.interval = float(interval_s)
        self.fn = fn
        self.realign(t)

    def realign(self, t: float) -> None:
        """Next time: the first multiple of the interval strictly after t."""
        self.next_time = (math.floor(t / self.interval + 1e-9) + 1) * self.interval

    def maybe_run(self, sim) -> bool:
        if sim.t < self.next_time - 1e-9 * self.interval:
            return False
        self.fn(sim)
        self.realign(sim.t)
        return True


def _rows(a: np.ndarray, n: int) -> np.ndarray:
    return np.array(a[:n], copy=True)


def state_dict(sim) -> dict:
    """A copy of everything `load_state` needs to continue `sim` exactly (see the module docstring)."""
    from engine.simulation import PARTICLE_FIELDS

    P = sim.P
    n, ng = int(P.n), int(P.ng)
    st: dict = {
        "format": FORMAT_VERSION,
        "engine": _engine_version(),
        "case": sim.spec.model_dump_json(),
        "t": float(sim.t),
        "steps": int(sim.steps),
        "n": n,
        "ng": ng,
        "n_initial": int(sim.n_initial),
        "rebuild_needed": bool(sim.rebuild_needed),
        "rebuilds": int(sim.rebuilds),
        "umax": float(sim._umax),
        "amax": float(sim._amax),
        "dt_sum": float(sim.dt_sum),
        "n_sum": float(sim.n_sum),
        "wall_corrections": int(getattr(sim, "wall_corrections", 0)),
        "particles_lost": int(getattr(sim, "particles_lost", 0)),
        "wall_time_s": float(elapsed_wall_s(sim)),
        "numba_threads": int(_numba_threads()),
        "restarts": json.dumps(getattr(sim, "restarts", [])),
        "density_excursions": json.dumps({"record": sim.density_excursions, "open": sim._excursion}),
    }
    for name in PARTICLE_FIELDS:
        st[f"p.{name}"] = _rows(getattr(P, name), n)
    # the cell binning of the last bin_particles call (a list rebuild or a gauge sample)
    g = sim.grid
    nbin = int(g.cell_start[-1])
    st["bin.cell_start"] = g.cell_start.copy()
    st["bin.sorted_idx"] = _rows(P.sorted_idx, nbin)
    st["nlist.nbr"] = _rows(sim.nlist.nbr, n)
    st["nlist.nnb"] = _rows(sim.nlist.nnb, n)
    st["mlist.nbr"] = _rows(sim.mlist.nbr, ng)
    st["mlist.nnb"] = _rows(sim.mlist.nnb, ng)
    bounds = getattr(sim, "bounds", None)  # row blocks of the pair passes, fixed at each list rebuild
    if bounds is not None:
        st["chunks.bounds"] = np.array(bounds, copy=True)
    # schedules and the samples so far
    st["sampler.next_time"] = float(sim.sampler.next_time)
    s = sim._samples
    k = len(s["t"])
    st["samples.t"] = np.array(s["t"], dtype=np.float64)
    st["samples.eta"] = np.array(s["eta"], dtype=np.float64).reshape(k, sim.gauge_x.size)
    st["samples.p"] = np.array(s["p"], dtype=np.float64).reshape(k, sim.probe_x.size)
    st["samples.mass"] = np.array(s["mass"], dtype=np.float64)
    st["samples.n"] = np.array(s["n"], dtype=np.int64)
    st["samples.umax"] = np.array(s["umax"], dtype=np.float64)
    st["observers"] = np.array(sorted(sim.observers), dtype=str)
    for name, (sched, _) in sim.observers.items():
        st[f"observer.{name}.next_time"] = float(sched.next_time)
    st["records"] = np.array(sorted(sim.records), dtype=str)
    for name, (get_state, _) in sim.records.items():
        for key, v in get_state().items():
            st[f"record.{name}.{key}"] = v
    st["timings"] = np.array(sorted(sim.timings), dtype=str)
    for name, v in sim.timings.items():
        st[f"timing.{name}"] = float(v)
    for name, v in sim.physics_guard.state_dict().items():
        st[f"guard.{name}"] = v
    b = sim.boundary
    if b is not None:
        for name in BOUNDARY_COUNTERS:
            st[f"boundary.{name}"] = int(getattr(b, name))
        for name, v in b.extra_state().items():
            st[f"boundary.extra.{name}"] = v
    return st


BOUNDARY_COUNTERS = ("created", "deleted", "layers_added", "layers_removed", "node_fallbacks")


def elapsed_wall_s(sim) -> float:
    """Compute time of the run so far, earlier sessions of a resumed run included."""
    wall0 = getattr(sim, "_wall0", None)
    return sim.wall_before_s if wall0 is None else time.perf_counter() - wall0


def _engine_version() -> str:
    import engine

    return str(engine.__version__)


def _numba_threads() -> int:
    try:
        import numba

        return numba.get_num_threads()
    except ImportError:  # pragma: no cover
        return 1


def _scalar(v):
    """A Python scalar from a scalar or a 0-d array (as np.load gives them back)."""
    return np.asarray(v).item()


REQUIRED = ("format", "engine", "case", "t", "steps", "n", "ng", "n_initial", "rebuild_needed", "rebuilds", "umax", "amax",
            "dt_sum", "n_sum", "wall_time_s", "bin.cell_start", "bin.sorted_idx", "nlist.nbr", "nlist.nnb",
            "mlist.nbr", "mlist.nnb", "sampler.next_time", "observers") + tuple(f"samples.{k}" for k in SAMPLE_KEYS)


def _flat(d: dict, pre: str = "") -> dict:
    out = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out.update(_flat(v, f"{pre}{k}."))
        else:
            out[f"{pre}{k}"] = v
    return out


def saved_case(state: dict, spec):
    """The state's case as this engine's spec model reads it: a field added to the model since the state was
    saved takes its default, so a state stays loadable when an option is added whose default is the old
    behaviour. ValueError when the model cannot read it (a field since removed or renamed)."""
    try:
        return type(spec).model_validate_json(str(_scalar(state["case"])))
    except ValueError as e:
        first = str(e).splitlines()[1:3]
        raise ValueError(f"the checkpoint's case cannot be read by this engine's case spec ({'; '.join(first)})") from e


def case_changes(saved, spec) -> dict[str, list]:
    """{dotted field: [saved's value, spec's value]} for each field of two resolved cases that differs."""
    old = _flat(saved.model_dump(mode="json"))
    new = _flat(spec.model_dump(mode="json"))
    return {k: [old.get(k), new.get(k)] for k in sorted(set(old) | set(new)) if old.get(k) != new.get(k)}


def check_compatible(sim, state: dict, restart: bool = False) -> dict[str, list]:
    """ValueError when state cannot continue sim (another case, format or observer set, or keys missing).

    restart: the case may differ from the state's in RESTART_FIELDS (a fixed dt replaced by the CFL step,
    a longer run), and in nothing else; a shorter duration must still lie after the state's time.
    Returns the case's changes (`case_changes`; empty unless a restart changed something)."""
    from engine.simulation import PARTICLE_FIELDS

    missing_keys = [k for k in REQUIRED + tuple(f"p.{f}" for f in PARTICLE_FIELDS) if k not in state]
    if sim.boundary is not None:
        missing_keys += [f"boundary.{c}" for c in BOUNDARY_COUNTERS if f"boundary.{c}" not in state]
        missing_keys += [f"boundary.extra.{c}" for c in sim.boundary.extra_state() if f"boundary.extra.{c}" not in state]
    if missing_keys:
        raise ValueError(f"checkpoint lacks {', '.join(missing_keys[:5])}{' ...' if len(missing_keys) > 5 else ''}")
    n = int(_scalar(state["n"]))
    short = [f for f in PARTICLE_FIELDS if np.shape(state[f"p.{f}"]) != (n,)]
    if short:
        raise ValueError(f"checkpoint particle field(s) {short[:3]} do not hold n = {n} rows")
    fmt = int(_scalar(state["format"]))
    if fmt != FORMAT_VERSION:
        raise ValueError(f"checkpoint format {fmt} is not {FORMAT_VERSION}")
    if str(_scalar(state["engine"])) != _engine_version():
        raise ValueError(f"checkpoint is of engine {_scalar(state['engine'])}, this is {_engine_version()}")
    saved = saved_case(state, sim.spec)
    changes: dict[str, list] = {}
    if saved.model_dump_json() != sim.spec.model_dump_json():
        if not restart:
            raise ValueError("checkpoint is of another case (its resolved spec differs)")
        changes = case_changes(saved, sim.spec)
        fixed = [k for k in changes if k not in RESTART_FIELDS]
        if fixed:
            raise ValueError(f"a restart may change only {', '.join(RESTART_FIELDS)}; the case also differs in "
                             + ", ".join(f"{k} ({changes[k][0]!r} -> {changes[k][1]!r})" for k in fixed[:5]))
    if restart and sim.spec.duration <= float(_scalar(state["t"])):
        raise ValueError(f"duration {sim.spec.duration:g} s does not lie after the checkpoint's "
                         f"t = {float(_scalar(state['t'])):g} s")
    if int(_scalar(state["ng"])) != sim.P.ng:
        raise ValueError(f"checkpoint has {int(_scalar(state['ng']))} ghost particles, the scene {sim.P.ng}")
    if np.asarray(state["bin.cell_start"]).shape != sim.grid.cell_start.shape:
        raise ValueError("checkpoint cell grid does not match the scene's")
    saved = {str(x) for x in np.atleast_1d(state["observers"])} if np.size(state["observers"]) else set()
    missing = saved - set(sim.observers)
    if missing:
        raise ValueError(f"checkpoint was taken with observer(s) {sorted(missing)} that this simulation lacks; "
                         "their schedules shortened steps, so it would not resume exactly")
    saved_records = {str(x) for x in np.atleast_1d(state["records"])} if np.size(state.get("records", ())) else set()
    lacking = set(sim.records) - saved_records
    if lacking:
        raise ValueError(f"checkpoint lacks the record(s) {sorted(lacking)} of this simulation's observers; "
                         "what they collected before the checkpoint would be lost")
    return changes


def load_state(sim, state: dict, restart: bool = False, source: str | None = None) -> None:
    """Put a state from `state_dict` into a fresh simulation of the same case; `sim.run()` then continues.

    restart: sim's case may differ from the state's in RESTART_FIELDS (`check_compatible`); the run then
    goes on from the state with its own time stepping, not bit for bit as the state's case would have,
    and the change is appended to `sim.restarts` (kept in later states and reported in summary.json), with
    source (where the state came from) when given.
    Raises ValueError (see `check_compatible`) and changes nothing when the state does not fit."""
    from engine.neighbors import NeighborList
    from engine.simulation import PARTICLE_FIELDS

    changes = check_compatible(sim, state, restart=restart)
    sim.restarts = json.loads(str(_scalar(state["restarts"]))) if "restarts" in state else []
    if changes:
        sim.restarts.append({"t": float(_scalar(state["t"])), "steps": int(_scalar(state["steps"])),
                             "changes": changes, **({"from": source} if source is not None else {})})
    P = sim.P
    n = int(_scalar(state["n"]))
    P.reserve(n)
    for name in PARTICLE_FIELDS:
        arr = getattr(P, name)
        src = np.asarray(state[f"p.{name}"])
        arr[:n] = src
        if name == "kind":
            arr[n:] = -1
        else:
            arr[n:] = 0
    P.n = n
    sim.n_initial = int(_scalar(state["n_initial"]))
    # binning
    g = sim.grid
    g.cell_start[:] = np.asarray(state["bin.cell_start"])
    sorted_idx = np.asarray(state["bin.sorted_idx"])
    P.sorted_idx[:] = 0
    P.sorted_idx[: sorted_idx.size] = sorted_idx
    # neighbour lists, at their saved widths, with room for the particle capacity
    nbr = np.asarray(state["nlist.nbr"])
    sim.nlist = NeighborList(P.capacity, nbr.shape[1])
    sim.nlist.nbr[:n] = nbr
    sim.nlist.nnb[:n] = np.asarray(state["nlist.nnb"])
    sim.layout_pairs()  # the pair cache of the kernel passes (its values are recomputed every evaluation)
    if "chunks.bounds" in state and hasattr(sim, "bounds"):
        sim.bounds = np.array(state["chunks.bounds"], dtype=np.int64)
        nch = sim.bounds.size - 1
        for buf in ("grad_buf", "rate_buf"):  # per-block accumulators, zeroed by every pass
            old = getattr(sim, buf, None)
            if old is not None:
                setattr(sim, buf, np.zeros((nch, old.shape[1], P.capacity)))
    mnbr = np.asarray(state["mlist.nbr"])
    sim.mlist = NeighborList(max(P.ng, 1), mnbr.shape[1])
    sim.mlist.nbr[: P.ng] = mnbr
    sim.mlist.nnb[: P.ng] = np.asarray(state["mlist.nnb"])
    # scalars
    sim.t = float(_scalar(state["t"]))
    sim.steps = int(_scalar(state["steps"]))
    sim.rebuild_needed = bool(_scalar(state["rebuild_needed"]))
    sim.rebuilds = int(_scalar(state["rebuilds"]))
    sim._umax = float(_scalar(state["umax"]))
    sim._amax = float(_scalar(state["amax"]))
    sim.dt_sum = float(_scalar(state["dt_sum"]))
    sim.n_sum = float(_scalar(state["n_sum"]))
    if "wall_corrections" in state:  # older checkpoints: none counted
        sim.wall_corrections = int(_scalar(state["wall_corrections"]))
    if "particles_lost" in state:
        sim.particles_lost = int(_scalar(state["particles_lost"]))
    if "density_excursions" in state:  # older checkpoints: none recorded (the band stopped runs at once)
        ex = json.loads(str(_scalar(state["density_excursions"])))
        sim.density_excursions, sim._excursion = ex["record"], ex["open"]
    sim.wall_before_s = float(_scalar(state["wall_time_s"]))
    # schedules and samples
    sim.sampler.next_time = float(_scalar(state["sampler.next_time"]))
    k = np.asarray(state["samples.t"]).size
    s = sim._samples
    s["t"] = [float(v) for v in np.asarray(state["samples.t"])]
    s["eta"] = [row.copy() for row in np.asarray(state["samples.eta"]).reshape(k, sim.gauge_x.size)]
    s["p"] = [row.copy() for row in np.asarray(state["samples.p"]).reshape(k, sim.probe_x.size)]
    s["mass"] = [float(v) for v in np.asarray(state["samples.mass"])]
    s["n"] = [int(v) for v in np.asarray(state["samples.n"])]
    s["umax"] = [float(v) for v in np.asarray(state["samples.umax"])]
    for name, (sched, _) in sim.observers.items():
        key = f"observer.{name}.next_time"
        if key in state:
            sched.next_time = float(_scalar(state[key]))
        else:  # an observer new to this session starts now, on its own grid of times
            sched.next_time = math.ceil(sim.t / sched.interval - 1e-9) * sched.interval
    for ckpt in sim.checkpointers.values():
        ckpt.realign(sim.t)
    for name in sim.timings:
        key = f"timing.{name}"
        if key in state:
            sim.timings[name] = float(_scalar(state[key]))
    sim.physics_guard.load_state({k[len("guard."):]: v for k, v in state.items() if k.startswith("guard.")})
    for name, (_, set_state) in sim.records.items():
        pre = f"record.{name}."
        set_state({k[len(pre):]: v for k, v in state.items() if k.startswith(pre)})
    b = sim.boundary
    if b is not None:
        for name in BOUNDARY_COUNTERS:
            setattr(b, name, int(_scalar(state[f"boundary.{name}"])))
        pre = "boundary.extra."
        b.load_extra_state({k[len(pre):]: v for k, v in state.items() if k.startswith(pre)})
