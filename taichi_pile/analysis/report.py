"""Everything measured together: `analyze` (one snapshot), `analyze_run` (a run and its
events), the result schema (which number sits where, its label, unit and format), the text
table, and analysis.json.

SCHEMA is the one list of the reported numbers: the text table (`format_table`) and the
columns of a sweep's results.csv (`result_columns`) both read the analyze_run result through it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from ..io.atomic import write_json_atomic
from ..io.snapshot import Snapshot
from ..progress import ProgressBar
from .contacts import (contact_modes, coordination, fabric_tensor, floor_pressure, normal_force_distribution,
                       orientation_distribution)
from .context import PileContext
from .events import COUNTED_KINDS, EventParams, detect_events, event_summary
from .packing import hexagonal_order, packing, void_histogram
from .repose import fit_angle_of_repose
from .stress_files import stress_summary, write_stress_files


class AnalysisError(ValueError):
    """A state the analyses cannot measure (discs at NaN, a pile below the floor); the message
    says why."""


def check_measurable(snap: Snapshot, pile: np.ndarray) -> None:
    """Refuse, with the reason, a state whose pile cannot be measured: an exploded or tunnelled
    run (the geometry would fail with a bare 'math domain error')."""
    bad = ~np.all(np.isfinite(snap.position), axis=1) | ~np.all(np.isfinite(snap.velocity), axis=1)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise AnalysisError(f"the state at t = {snap.time:g} s cannot be measured: disc {i} is at "
                            f"{tuple(snap.position[i].tolist())} with velocity {tuple(snap.velocity[i].tolist())} "
                            f"({int(bad.sum())} discs not finite): the run exploded")
    if pile.any() and snap.floor and float((snap.position[pile, 1] + snap.radius[pile]).max()) <= 0.0:
        raise AnalysisError(f"the state at t = {snap.time:g} s cannot be measured: its pile of "
                            f"{int(pile.sum())} discs lies below the floor y = 0 (they fell through it: "
                            f"the run exploded or its discs tunnelled)")


def analyze(snap: Snapshot, gravity: float = 9.81, period: float | None = None) -> dict[str, Any]:
    """Every measure of one snapshot, as a JSON-serialisable dict (NaN written as null); a
    state that cannot be measured raises an AnalysisError saying why. gravity (m/s^2): for the
    floor's load against the discs' weight; period: a periodic x's length (config
    domain.periodic_x) for the stresses."""
    if snap.n_discs and not np.all(np.isfinite(snap.position)):
        check_measurable(snap, np.zeros(snap.n_discs, dtype=bool))
    ctx = PileContext.of(snap)
    pile = ctx.pile
    check_measurable(snap, pile)
    fit = fit_angle_of_repose(snap, ctx=ctx)
    pk = packing(snap, ctx=ctx)
    voids = pk.void_areas / ctx.mean_disc_area if len(pk.void_areas) else np.zeros(0)
    core = pk.core_discs if len(pk.core_discs) else None
    out = {
        "time": float(snap.time),
        "n_discs": int(snap.n_discs),
        "n_pile": int(pile.sum()),
        "n_apart": int(snap.n_discs - pile.sum()),
        "height": fit.height,
        "width": float((snap.position[pile, 0] + snap.radius[pile]).max()
                       - (snap.position[pile, 0] - snap.radius[pile]).min()) if pile.any() else math.nan,
        "angle_left": fit.left.angle, "angle_left_err": fit.left.error, "angle_left_n": fit.left.n_points,
        "angle_right": fit.right.angle, "angle_right_err": fit.right.error, "angle_right_n": fit.right.n_points,
        "angle_mean": float(np.nanmean([fit.left.angle, fit.right.angle]))
        if not (math.isnan(fit.left.angle) and math.isnan(fit.right.angle)) else math.nan,
        "packing_fraction": pk.fraction,
        "core_area": pk.core_area,
        "n_core_discs": int(pk.core_discs.sum()) if len(pk.core_discs) else 0,
        "voids": {"n_closed": int(len(voids)), "n_cut": pk.n_voids_cut,
                  "mean_area_rel": float(voids.mean()) if len(voids) else math.nan,
                  "median_area_rel": float(np.median(voids)) if len(voids) else math.nan,
                  "max_area_rel": float(voids.max()) if len(voids) else math.nan,
                  "histogram": void_histogram(voids) if len(voids) else {}},
        **hexagonal_order(snap, core=core, ctx=ctx),
        "coordination": coordination(snap, core=core, ctx=ctx),
        **contact_modes(snap),
        "normal_force": normal_force_distribution(snap),
        "orientation": orientation_distribution(snap),
        "fabric": fabric_tensor(snap),
        "floor_pressure": floor_pressure(snap, ctx=ctx),
        "kinetic_energy": snap.kinetic_energy(),
        **stress_summary(snap, ctx, pk.fraction, gravity, period),
    }
    return _jsonable(out)


def analyze_run(run, events: bool = True, event_params: EventParams | None = None, stride: int = 1,
                progress: bool = False) -> dict[str, Any]:
    """All numbers of a run: the final state (`analyze`) and the events of its snapshot series
    (every `stride`-th frame; a progress bar on stderr with progress=True). JSON-serialisable."""
    final = run.final
    out: dict[str, Any] = {"run": str(getattr(run, "path", ""))}
    try:
        cfg = run.config
        gravity, period = float(math.hypot(*cfg.gravity)), cfg.domain.periodic_x or None
        out["config"] = {"mu_s": cfg.material.mu_s, "mu_d": cfg.material.mu_d,
                         "floor_mu_s": cfg.floor_material.mu_s, "floor_mu_d": cfg.floor_material.mu_d,
                         "restitution": cfg.material.restitution, "seed": cfg.seed,
                         "n_discs": cfg.deposition.n_discs, "diameters": cfg.deposition.diameters.distribution}
    except Exception:  # noqa: BLE001 - a run without a readable config still has numbers
        out["config"] = {}
        gravity, period = 9.81, None
    try:
        out["final"] = analyze(final, gravity, period)
    except AnalysisError as exc:  # name the run
        raise AnalysisError(f"{getattr(run, 'path', 'run')}: {exc}") from None
    if events:
        frames = _Strided(run.snapshots, stride, progress)
        ev = detect_events(frames, event_params)
        frames.close()
        out["events"] = {"n_frames": len(frames), "summary": event_summary(ev),
                         "list": [e.to_dict() for e in ev]}
    return _jsonable(out)


class _Strided(Sequence):
    """Every stride-th frame of a series; reports the frames read on a progress bar."""

    def __init__(self, seq, stride, progress=False):
        self.seq, self.stride = seq, max(int(stride), 1)
        self.bar = ProgressBar(len(self), label="events", enabled=progress)

    def __len__(self):
        return (len(self.seq) + self.stride - 1) // self.stride

    def __getitem__(self, k):
        self.bar.update(k + 1, f"frame {k + 1}/{len(self)}")
        return self.seq[k * self.stride]

    def close(self):
        self.bar.close(f"{len(self)} frames")


def _jsonable(x):
    """x with numpy types as Python ones and NaN / inf as None, for strict JSON."""
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return _jsonable(x.tolist())
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, (np.bool_, bool)):
        return bool(x)
    if isinstance(x, (float, np.floating)):
        v = float(x)
        return None if (math.isnan(v) or math.isinf(v)) else v
    return x


def write_analysis(run, out: str | Path | None = None, events: bool = True, stride: int = 1,
                   progress: bool = False, stress: bool = True) -> dict[str, Any]:
    """Analyse a run and write analysis.json into `out` (default: the run directory), and with
    stress=True the final state's stress files (analysis/stress_files.py); the figures are
    taichi_pile.viz.figures.write_figures'. Returns {"results": the dict, "files": [paths
    written]}."""
    res = analyze_run(run, events=events, stride=stride, progress=progress)
    out = Path(out) if out is not None else Path(run.path)
    out.mkdir(parents=True, exist_ok=True)
    path = out / "analysis.json"
    write_json_atomic(path, res)
    files = [str(path)]
    if stress:
        try:
            period = run.config.domain.periodic_x or None
        except Exception:  # noqa: BLE001 - as in analyze_run
            period = None
        files += write_stress_files(run.final, out, period)
    return {"results": res, "files": files}


# --------------------------------------------------------------------------------------------
# The schema of the reported numbers
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Field:
    """One reported number of an analyze_run result."""

    key: str  # its name: the results.csv column
    path: tuple[str, ...]  # where it sits in the analyze_run result
    label: str  # what it is, in words (the table's row name)
    unit: str = ""  # "" for counts and ratios
    fmt: str = ".3f"  # how the table writes it (a format spec; a list: each item, joined)
    column: bool = True  # a results.csv column

    @property
    def title(self) -> str:
        return f"{self.label} ({self.unit})" if self.unit else self.label


def _event_count(kind: str) -> Field:
    # surface_avalanche -> n_avalanches, internal_landslide -> n_landslides, crater -> n_craters
    return Field(f"n_{kind.rsplit('_', 1)[-1]}s", ("events", "summary", kind, "count"),
                 f"events: {kind.replace('_', ' ')}")


SCHEMA: list[Field] = [
    Field("n_discs", ("final", "n_discs"), "discs"),
    Field("n_pile", ("final", "n_pile"), "discs in the pile"),
    Field("n_apart", ("final", "n_apart"), "discs apart from the pile"),
    Field("height", ("final", "height"), "height", "m"),
    Field("angle_left", ("final", "angle_left"), "angle of repose left", "deg", ".2f"),
    Field("angle_left_err", ("final", "angle_left_err"), "angle of repose left, standard error", "deg", ".2f"),
    Field("angle_right", ("final", "angle_right"), "angle of repose right", "deg", ".2f"),
    Field("angle_right_err", ("final", "angle_right_err"), "angle of repose right, standard error", "deg", ".2f"),
    Field("angle_mean", ("final", "angle_mean"), "angle of repose, mean of the flanks", "deg", ".2f"),
    Field("packing_fraction", ("final", "packing_fraction"), "packing fraction (core)", fmt=".4f"),
    Field("n_voids", ("final", "voids", "n_closed"), "closed voids", column=False),
    Field("void_area", ("final", "voids", "mean_area_rel"), "mean void area", "disc areas", column=False),
    Field("psi6", ("final", "psi6"), "psi6 (pile)"),
    Field("psi6_core", ("final", "psi6_core"), "psi6 (core)"),
    Field("coordination", ("final", "coordination", "mean"), "coordination (pile)", fmt=".2f"),
    Field("coordination_core", ("final", "coordination", "mean_core"), "coordination (core)", fmt=".2f"),
    Field("floor_contacts", ("final", "coordination", "floor_contacts"), "floor contacts"),
    Field("rattler_fraction", ("final", "coordination", "rattler_fraction"), "rattlers (z <= 1)"),
    Field("static_fraction", ("final", "static_fraction"), "static contacts"),
    Field("fabric_anisotropy", ("final", "fabric", "anisotropy"), "fabric anisotropy"),
    Field("fabric_direction", ("final", "fabric", "direction"), "fabric direction", "deg", ".1f"),
    Field("force_std", ("final", "normal_force", "std"), "F_n / <F_n>: std"),
    Field("force_above_2", ("final", "normal_force", "fraction_above_2"), "P(F_n / <F_n> > 2)", column=False),
    Field("orientation_peaks", ("final", "orientation", "peaks"), "orientation peaks", "deg", ".0f", column=False),
    Field("floor_load", ("final", "floor_pressure", "total"), "floor load", "N", ".2f", column=False),
    Field("floor_dip_ratio", ("final", "floor_pressure", "dip_ratio"), "floor dip ratio"),
    *[_event_count(kind) for kind in COUNTED_KINDS],
    # the stresses (analysis/stress_files.py); after the events, so that the older columns of
    # results.csv keep their places
    Field("dip_ratio", ("final", "base_pressure", "dip_ratio"), "base pressure dip (smoothed, 2 d)"),
    Field("dip_ratio_1d", ("final", "base_pressure", "sensitivity", "1d"), "base pressure dip (smoothed, 1 d)"),
    Field("dip_ratio_3d", ("final", "base_pressure", "sensitivity", "3d"), "base pressure dip (smoothed, 3 d)"),
    Field("dip_ratio_5d", ("final", "base_pressure", "sensitivity", "5d"), "base pressure dip (smoothed, 5 d)"),
    Field("load_over_weight", ("final", "base_pressure", "load_over_weight"), "floor load / weight", fmt=".4f"),
    Field("mean_pressure", ("final", "stress", "mean_pressure"), "mean pressure of the pile's discs", "N/m", ".1f"),
]
FIELDS = {f.key: f for f in SCHEMA}

# The rows of the text table: (row name, or None for the title of its one field; the fields
# shown in it; what separates them). The event rows only appear when a result has events.
TABLE: list[tuple[str | None, tuple[str, ...], str]] = [
    ("discs (pile / apart)", ("n_pile", "n_apart"), " / "),
    (None, ("height",), ""),
    (None, ("angle_left", "angle_left_err"), " +- "),
    (None, ("angle_right", "angle_right_err"), " +- "),
    (None, ("packing_fraction",), ""),
    ("closed voids / mean area (disc areas)", ("n_voids", "void_area"), " / "),
    ("psi6 (pile / core)", ("psi6", "psi6_core"), " / "),
    ("coordination (pile / core)", ("coordination", "coordination_core"), " / "),
    (None, ("floor_contacts",), ""),
    (None, ("rattler_fraction",), ""),
    (None, ("static_fraction",), ""),
    ("F_n / <F_n>: std, P(f > 2)", ("force_std", "force_above_2"), ", "),
    (None, ("orientation_peaks",), ""),
    ("fabric anisotropy / direction", ("fabric_anisotropy", "fabric_direction"), " / "),
    ("floor load (N), dip ratio", ("floor_load", "floor_dip_ratio"), ", "),
    ("floor load / weight", ("load_over_weight",), ""),
    ("base pressure dip, smoothed at 1 / 2 / 3 / 5 d", ("dip_ratio_1d", "dip_ratio", "dip_ratio_3d", "dip_ratio_5d"),
     " / "),
    (None, ("mean_pressure",), ""),
    *[(None, (f.key,), "") for f in SCHEMA if f.path[0] == "events"],
]


def value(result: dict[str, Any], f: Field):
    """The number `f` of an analyze_run result (or of a bare `analyze` result); None where
    the result does not have it."""
    node: Any = result if "final" in result else {"final": result}
    for step in f.path:
        node = node.get(step) if isinstance(node, dict) else None
    return node


def format_value(v, spec: str = ".3f") -> str:
    if v is None:
        return "-"
    if isinstance(v, list):
        return ", ".join(format(p, spec) for p in v) or "-"
    if isinstance(v, float):
        return "nan" if math.isnan(v) else format(v, spec)
    return str(v)


def result_columns(result: dict[str, Any]) -> dict[str, Any]:
    """The results.csv columns of one analyze_run result, by column name."""
    return {f.key: value(result, f) for f in SCHEMA if f.column}


def format_table(results) -> str:
    """A plain-text table of `analyze_run` (or `analyze`) results; a list of them gives one
    column each."""
    many = results if isinstance(results, (list, tuple)) else [results]
    with_events = any(r.get("events") for r in many)
    rows = []
    for name, keys, sep in TABLE:
        fields = [FIELDS[k] for k in keys]
        if fields[0].path[0] == "events" and not with_events:
            continue
        rows.append([name or fields[0].title] +
                    [sep.join(format_value(value(r, f), f.fmt) for f in fields) for r in many])
    if len(many) > 1:
        rows.insert(0, ["run"] + [Path(r.get("run", "")).name or f"#{k}" for k, r in enumerate(many)])
    widths = [max(len(row[c]) for row in rows) for c in range(len(rows[0]))]
    return "\n".join("  ".join(cell.ljust(w) for cell, w in zip(row, widths)).rstrip() for row in rows)


def aggregate(rows: list[dict[str, Any]], x: str, group_by: list[str], y: str = "angle_mean"):
    """{series (values of group_by): [(x, mean, std, n), ...]} of result rows (results.csv),
    over the seeds of each point."""
    series: dict[tuple, dict[Any, list[float]]] = {}
    for r in rows:
        key = tuple(r.get(g) for g in group_by)
        v = r.get(y)
        if v is None or (isinstance(v, float) and math.isnan(v)):
            continue
        series.setdefault(key, {}).setdefault(r[x], []).append(float(v))
    out = {}
    for key, pts in series.items():
        out[key] = [(xv, float(np.mean(vs)), float(np.std(vs, ddof=1)) if len(vs) > 1 else 0.0, len(vs))
                    for xv, vs in sorted(pts.items(), key=lambda kv: float(kv[0]))]
    return out
