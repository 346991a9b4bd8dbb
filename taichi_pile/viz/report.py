"""report.html beside a run: what a scientist sends a colleague about one run.

Sections (each a <section id=...>, in this order): the movie (its poster the final pile), the
stills (drop order, force network, how far each disc moved after it landed: the whole run's
slides, not one frame), the summary, the time series (timeseries.csv as plots, axes labelled
with units), the analysis table, the events (every kind, "other" too, their sizes and the
largest of them), the analysis figures, the parameters (non-defaults marked, unset keys left
out) and the provenance (versions, date, machine, seed, wall time, arch). Numbers are rounded
to what they mean (4 significant digits unless a field says otherwise).

The page links files in the run directory (relative, no network); single_file=True writes one
file instead, report_single.html, with every image and the movie in it (base64 data: URIs),
that a mail client can carry. A small page script records in the page itself whether its media
loaded (body data-video-duration, data-images-ok), for a browser check.
"""

from __future__ import annotations

import base64
import dataclasses
import html
import json
import math
import time
from pathlib import Path

import numpy as np

from ..analysis import EVENT_KINDS, pile_mask
from ..analysis.report import SCHEMA, format_value, value, write_analysis
from ..analysis.timeseries import FILE as TIMESERIES, write_timeseries
from ..io.atomic import write_text_atomic
from ..progress import ProgressBar
from .camera import View
from .figures import plot_timeseries, write_figures
from .movie import write_movie, write_png, write_still
from .render import RenderError, render

MOVIE = "report_movie.mp4"
LANDED = "report_landed.png"
STILLS = (("report_order.png", "the final pile, coloured by drop order", {"colour_by": "order"}),
          ("report_forces.png", "its force network: line width ~ normal force",
           {"colour_by": "order", "force_network": True}),
          ("report_photoelastic.png", "the photoelastic view (dark field: fringes of sigma_1 - sigma_2)",
           {"colour_by": "photoelastic"}),
          (LANDED, "how far each disc moved after it came to rest in the pile (log scale): the slides "
                   "and the creep of the whole run", None))
POSTER = STILLS[0][0]
TIMESERIES_FIGURE = "report_timeseries.png"
FIGURES = (("analysis_angle.png", "angle of repose fit"), ("analysis_rose.png", "contact orientations"),
           ("analysis_forces.png", "normal force distribution"), ("analysis_events.png", "event timeline"),
           ("analysis_event_sizes.png", "event size distribution"))
# (summary.json key, label, format)
SUMMARY_KEYS = (("n_discs", "discs", "d"), ("discs_apart_from_pile", "discs apart from the pile", "d"),
                ("simulated_time", "simulated time (s)", ".2f"), ("steps", "steps", ","),
                ("settled", "settled", ""), ("wall_time_s", "wall time (s)", ".1f"),
                ("disc_steps_per_s", "disc-steps per second", ".3g"),
                ("max_overlap_ratio", "largest overlap / smaller radius", ".3f"),
                ("max_stability_index", "largest stability index C", ".3f"), ("frames", "frames", "d"))
SECTIONS = ("movie", "stills", "summary", "timeseries", "analysis", "events", "figures", "parameters",
            "provenance")
LARGEST_EVENTS = 12

SELF_CHECK = """
<script>
(function () {
  var body = document.body;
  function images() {
    var imgs = Array.prototype.slice.call(document.images);
    return Promise.all(imgs.map(function (im) {
      return im.complete ? Promise.resolve() : new Promise(function (ok) { im.onload = im.onerror = ok; });
    })).then(function () {
      body.dataset.imagesOk = String(imgs.every(function (im) { return im.naturalWidth > 0 && im.naturalHeight > 0; }));
      body.dataset.images = String(imgs.length);
    });
  }
  function video() {
    var v = document.querySelector("video");
    if (!v) { body.dataset.videoDuration = "none"; return Promise.resolve(); }
    return new Promise(function (ok) {
      function done() { body.dataset.videoDuration = String(v.duration); ok(); }
      if (v.readyState >= 1) { done(); }
      else if (v.error || v.networkState === 3) { body.dataset.videoDuration = "error"; ok(); }
      else {
        v.addEventListener("loadedmetadata", done);
        v.addEventListener("error", function () { body.dataset.videoDuration = "error"; ok(); });
      }
    });
  }
  window.addEventListener("load", function () {
    body.dataset.sections = Array.prototype.map.call(document.querySelectorAll("section"),
      function (s) { return s.id; }).join(" ");
    Promise.all([images(), video()]).then(function () { body.dataset.checked = "true"; });
  });
})();
</script>
"""

STYLE = """
body { font-family: sans-serif; margin: 1.5em auto; max-width: 1000px; color: #222; line-height: 1.35; }
figure { display: inline-block; margin: 0.5em; vertical-align: top; max-width: 100%; }
#stills figure { width: 31%; margin: 0.5% 0.8%; }
#figures figure { width: 47%; margin: 0.5% 1%; }
#stills img, #figures img { width: 100%; }
figcaption { font-size: 0.9em; color: #555; }
img, video { max-width: 100%; border: 1px solid #ccc; }
table { border-collapse: collapse; margin: 0.5em 0; }
th, td { padding: 2px 10px; border-bottom: 1px solid #ddd; text-align: left; vertical-align: top; }
td.num { text-align: right; font-variant-numeric: tabular-nums; }
tr.changed td, tr.changed th { background: #fff4d6; }
h2 { border-bottom: 2px solid #ddd; padding-bottom: 0.2em; margin-top: 1.6em; }
.note { color: #555; font-size: 0.9em; }
"""


# ---- numbers -------------------------------------------------------------------------------------


def fmt(v, spec: str = ".4g") -> str:
    """A number as the report writes it: rounded to what it means; - for none."""
    if v is None:
        return "-"
    if isinstance(v, (bool, np.bool_)):
        return "yes" if v else "no"
    if isinstance(v, (int, np.integer)):
        return format(int(v), "," if spec == "," else "d")
    if isinstance(v, (float, np.floating)):
        v = float(v)
        if math.isnan(v):
            return "-"
        if math.isinf(v):
            return "never" if v > 0 else "-inf"
        if spec in ("d", ","):
            return format(int(round(v)), ",")
        return format(v, spec or ".4g")
    if isinstance(v, (list, tuple)):
        return "(" + ", ".join(fmt(x, spec) for x in v) + ")"
    return str(v)


def _table(rows, head=None, numeric: bool = True, changed=()) -> str:
    out = ["<table>"]
    if head:
        out.append("<tr>" + "".join(f"<th>{html.escape(h)}</th>" for h in head) + "</tr>")
    for k, row in enumerate(rows):
        cls = ' class="changed"' if k in changed else ""
        cells = [f"<th>{html.escape(str(row[0]))}</th>"]
        cells += [f'<td{" class=num" if numeric else ""}>{html.escape(str(c))}</td>' for c in row[1:]]
        out.append(f"<tr{cls}>" + "".join(cells) + "</tr>")
    return "".join(out) + "</table>"


# ---- parameters and provenance -------------------------------------------------------------------


def _flat(d, prefix: str = "") -> dict:
    """A nested configuration dict as dotted keys (lists of tables as key[k].field)."""
    out = {}
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(_flat(v, key + "."))
        elif isinstance(v, list) and v and all(isinstance(x, dict) for x in v):
            for i, x in enumerate(v):
                out.update(_flat(x, f"{key}[{i}]."))
        else:
            out[key] = v
    return out


def parameter_rows(cfg) -> tuple[list[tuple[str, str, str]], list[int]]:
    """(key, value, default) of every key that has a value (unset keys, which follow another
    one, are left out), the changed ones first; and the indices of the changed rows."""
    from ..config import Config

    now, default = _flat(cfg.to_dict()), _flat(Config().to_dict())
    rows = [(k, fmt(v), "" if default.get(k) == v else (fmt(default[k]) if default.get(k) is not None
                                                            else "unset"))
            for k, v in now.items() if v is not None]
    changed = [r for r in rows if r[2]]
    rows = changed + [r for r in rows if not r[2]]
    return rows, list(range(len(changed)))


def provenance_rows(run) -> list[tuple[str, str]]:
    m = run.manifest
    versions = m.get("versions", {})
    machine = m.get("machine", {})
    summary = _summary(run)
    try:
        seed = run.config.seed
    except Exception:  # noqa: BLE001 - a run without a readable config still gets its page
        seed = None
    rows = [("taichi-pile", versions.get("taichi_pile")), ("Taichi", versions.get("taichi")),
            ("numpy", versions.get("numpy")), ("Python", versions.get("python")),
            ("run started", m.get("started")), ("machine", machine.get("host")),
            ("platform", machine.get("platform")), ("processor", machine.get("processor")),
            ("CPUs", machine.get("cpus")), ("arch", m.get("arch")), ("precision", m.get("precision")),
            ("kernel mode", m.get("kernel_mode")), ("seed", seed),
            ("wall time (s)", fmt(summary.get("wall_time_s"), ".1f") if "wall_time_s" in summary else None),
            ("report written", time.strftime("%Y-%m-%dT%H:%M:%S%z"))]
    return [(k, fmt(v)) for k, v in rows if v is not None]


def _summary(run) -> dict:
    try:
        return run.summary
    except Exception:  # noqa: BLE001 - the page says what it has
        return {}


# ---- the stills ----------------------------------------------------------------------------------


# a disc has landed once it is in the pile and slower than this (m/s): a disc that has just
# touched the pile still rolls down its flank, which is its fall, not a slide of the pile
LANDED_SPEED = 0.01


def landed_positions(run) -> np.ndarray:
    """Where each disc of the final state was in the first frame that has it in the pile and
    slower than LANDED_SPEED (its final position if never): the reference of
    `write_landed_still`."""
    final = run.final
    pos = final.position.astype(float).copy()
    seen = np.zeros(final.n_discs, dtype=bool)
    for snap in run.snapshots:
        n = min(snap.n_discs, final.n_discs)
        slow = np.hypot(*snap.velocity[:n].astype(float).T) < LANDED_SPEED
        new = pile_mask(snap)[:n] & slow & ~seen[:n]
        pos[:n][new] = snap.position[:n][new]
        seen[:n] |= new
    return pos


def write_landed_still(run, path, width: int = 960) -> Path:
    """The final pile coloured by how far each disc moved after it landed, on a log scale from
    1/1000 of the largest such distance to the largest: the landslides and the creep of the
    whole run in one picture (one frame's displacement shows almost nothing)."""
    final = run.final
    previous = dataclasses.replace(final, position=landed_positions(run))
    moved = np.hypot(*(final.position.astype(float) - previous.position).T) if final.n_discs else np.zeros(0)
    hi = max(float(moved.max()) if len(moved) else 0.0, 1e-6)
    view = dataclasses.replace(View.for_pile(run, width), displacement_range=(hi / 1000, hi),
                               displacement_label="moved after landing (mm, log)")
    return write_png(render(final, view=view, colour_by="displacement", previous=previous), path)


# ---- the page ------------------------------------------------------------------------------------


def _events_section(results) -> str:
    ev = results.get("events") or {}
    summary, items = ev.get("summary", {}), ev.get("list", [])
    rows = [(k.replace("_", " "), fmt(summary.get(k, {}).get("count", 0), "d"),
             fmt(summary.get(k, {}).get("mean_size"), ".3g"), fmt(summary.get(k, {}).get("max_size"), "d"))
            for k in EVENT_KINDS]
    table = _table(rows, ("kind", "events", "mean size (discs)", "largest (discs)"))
    largest = sorted(items, key=lambda e: -e["size"])[:LARGEST_EVENTS]
    big = _table([(e["kind"].replace("_", " "), f"{e['t_start']:.2f}-{e['t_end']:.2f}", fmt(e["size"], "d"),
                   fmt(e["depth"] * 1000, ".3g"), fmt(e["displacement"] * 1000, ".3g"),
                   f"({e['x']:.3f}, {e['y']:.3f})") for e in largest],
                 ("kind", "time (s)", "discs", "deepest (mm)", "moved (mm)", "where (x, y) (m)"))
    n_frames = ev.get("n_frames", 0)
    return (f"<p>Rearrangements between consecutive frames ({n_frames} frames), classified as in "
            f"docs/analysis.md; \"other\" is anything else that moved (a single surface disc rolling) and "
            f"is not counted in the analysis table.</p>{table}"
            f"<h3>The {len(largest)} largest events</h3>{big}")


def write_report(run, width: int = 960, progress: bool = False, single_file: bool = False) -> Path:
    """Write RUN_DIR/report.html (single_file: RUN_DIR/report_single.html, every image and the
    movie embedded) and the files it shows (report_movie.mp4, the stills, the time-series
    figure, the analysis figures; analysis.json and timeseries.csv when missing); returns the
    page's path."""
    out = Path(run.path)
    bar = ProgressBar(5, f"report {out.name}", enabled=progress, unit="parts")
    path = out / "analysis.json"
    if path.exists():
        try:
            results = json.loads(path.read_text())
        except (OSError, ValueError) as exc:
            raise RenderError(f"{path}: cannot read it ({exc}); delete it to analyse again") from None
    else:  # its own errors (a file that cannot be written, a pile that cannot be measured) as they are
        results = write_analysis(run)["results"]
    if not isinstance(results, dict) or "events" not in results:
        results = write_analysis(run)["results"]
    if not (out / TIMESERIES).exists():
        write_timeseries(run)
    bar.update(1, "analysis")
    write_movie(run, out / MOVIE, width=width, events=True)
    bar.update(2, "movie")
    for name, _, kw in STILLS:
        if kw is None:
            write_landed_still(run, out / name, width=width)
        else:
            write_still(run, out / name, width=width, **kw)
    bar.update(3, "stills")
    plot_timeseries(run.timeseries, out / TIMESERIES_FIGURE)
    figures = {Path(f).name for f in write_figures(run.final, results, out)}
    bar.update(4, "figures")

    def src(name: str) -> str:
        if not single_file:
            return name
        kind = "video/mp4" if name.endswith(".mp4") else "image/png"
        return f"data:{kind};base64," + base64.b64encode((out / name).read_bytes()).decode("ascii")

    def figure(name: str, caption: str) -> str:
        return (f'<figure><img src="{src(name)}" alt="{html.escape(caption)}">'
                f"<figcaption>{html.escape(caption)}</figcaption></figure>")

    summary = _summary(run)
    summary_rows = [(label, fmt(summary[key], spec)) for key, label, spec in SUMMARY_KEYS if key in summary]
    if summary.get("stopped_early"):
        summary_rows.append(("stopped early", summary["stopped_early"]))
    analysis_rows = [(f.title, format_value(value(results, f), f.fmt)) for f in SCHEMA
                     if value(results, f) is not None and f.path[0] != "events"]
    try:
        params, changed = parameter_rows(run.config)
        parameters = (f"<p>{len(changed)} of {len(params)} values differ from the defaults (the paper's "
                      f"polydisperse run): highlighted, first, with the default beside them. Keys left unset "
                      f"(those that follow another, e.g. floor.* follows material.*) are not listed.</p>"
                      + _table(params, ("key", "value", "default"), numeric=False, changed=changed))
    except Exception:  # noqa: BLE001 - a run without a readable config still gets its page
        parameters = "<p>(no readable configuration)</p>"
    n_discs = summary.get("n_discs", run.final.n_discs)
    t_end = summary.get("simulated_time", run.final.time)
    csv_link = (f'<a href="{TIMESERIES}">{TIMESERIES}</a>' if not single_file else TIMESERIES)
    page = f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>{html.escape(out.name)}: taichi-pile run</title>
<style>{STYLE}</style></head>
<body>
<h1>{html.escape(out.name)}</h1>
<p>{fmt(n_discs, "d")} discs dropped and simulated for {fmt(t_end, ".2f")} s with taichi-pile
(2D discs, the stick-slip contact law of Hasan et al.).</p>
<section id="movie"><h2>Movie</h2>
<video src="{src(MOVIE)}" poster="{src(POSTER)}" controls muted preload="metadata" width="{width}"></video>
<p class="note">Events are lit up while they happen, one colour per kind (the colours of the event figures below); the strip at the bottom marks
the events of the whole run and where the movie is. The inset shows the drop column.</p></section>
<section id="stills"><h2>Stills</h2>
{"".join(figure(n, t) for n, t, _ in STILLS)}</section>
<section id="summary"><h2>Summary</h2>
{_table(summary_rows)}</section>
<section id="timeseries"><h2>Time series</h2>
<p>One point a frame, from {csv_link} in the run directory (`Run.timeseries`). Height, width, angles,
packing and coordination are those of the pile, the largest group of discs connected by contacts
(docs/analysis.md): while discs land, contacts open and close and the group, and with it these
measures, flickers from frame to frame; the settled pile's values are the analysis table's.</p>
{figure(TIMESERIES_FIGURE, "how the pile evolved")}</section>
<section id="analysis"><h2>Analysis of the final pile</h2>
{_table(analysis_rows)}</section>
<section id="events"><h2>Events</h2>
{_events_section(results)}</section>
<section id="figures"><h2>Figures</h2>
{"".join(figure(n, t) for n, t in FIGURES if n in figures)}</section>
<section id="parameters"><h2>Parameters</h2>
{parameters}</section>
<section id="provenance"><h2>Provenance</h2>
{_table(provenance_rows(run), numeric=False)}</section>
{SELF_CHECK}
</body></html>
"""
    page_path = out / ("report_single.html" if single_file else "report.html")
    write_text_atomic(page_path, page)
    bar.close(page_path.name)
    return page_path
