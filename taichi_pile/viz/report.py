"""report.html beside a run: its movie, stills, analysis table and figures, summary and
configuration on one self-contained page (relative links to files in the run directory, no
network). A small page script records in the page itself whether its media loaded
(body data-video-duration, data-images-ok), for a browser check."""

from __future__ import annotations

import html
import json
from pathlib import Path

from ..analysis.report import SCHEMA, format_value, value, write_analysis
from ..io.atomic import write_text_atomic
from ..progress import ProgressBar
from .figures import write_figures
from .movie import write_movie, write_still
from .render import RenderError

MOVIE = "report_movie.mp4"
STILLS = (("report_order.png", "drop order", {"colour_by": "order"}),
          ("report_forces.png", "force network", {"colour_by": "order", "force_network": True}),
          ("report_displacement.png", "displacement in the last frame", {"colour_by": "displacement"}),
          ("report_photoelastic.png", "photoelastic view (dark field, fringes of sigma_1 - sigma_2)",
           {"colour_by": "photoelastic"}))
FIGURES = (("analysis_angle.png", "angle of repose fit"), ("analysis_rose.png", "contact orientations"),
           ("analysis_forces.png", "normal force distribution"), ("analysis_events.png", "event timeline"))
SUMMARY_KEYS = (("wall_time_s", "wall time (s)"), ("steps", "steps"), ("simulated_time", "simulated time (s)"),
                ("settled", "settled"), ("max_stability_index", "largest stability index C"),
                ("max_overlap_ratio", "largest overlap / smaller radius"), ("n_discs", "discs"),
                ("discs_apart_from_pile", "discs apart from the pile"), ("frames", "frames"))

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
    Promise.all([images(), video()]).then(function () { body.dataset.checked = "true"; });
  });
})();
</script>
"""


def _table(rows) -> str:
    return "<table>" + "".join(f"<tr><th>{html.escape(str(k))}</th><td>{html.escape(str(v))}</td></tr>"
                               for k, v in rows) + "</table>"


def write_report(run, width: int = 960, progress: bool = False) -> Path:
    """Write RUN_DIR/report.html and the files it shows (report_movie.mp4, the stills, the
    analysis figures; analysis.json when it is missing); returns the page's path."""
    out = Path(run.path)
    bar = ProgressBar(4, f"report {out.name}", enabled=progress, unit="parts")
    path = out / "analysis.json"
    try:
        results = json.loads(path.read_text()) if path.exists() else write_analysis(run)["results"]
    except (OSError, ValueError) as exc:
        raise RenderError(f"{path}: cannot read it ({exc}); delete it to analyse again") from None
    if not isinstance(results, dict) or "events" not in results:
        results = write_analysis(run)["results"]
    bar.update(1, "analysis")
    write_movie(run, out / MOVIE, width=width, events=True)
    bar.update(2, "movie")
    for name, _, kw in STILLS:
        write_still(run, out / name, width=width, **kw)
    figures = {Path(f).name for f in write_figures(run.final, results, out)}
    bar.update(3, "stills and figures")
    summary = run.summary
    analysis_rows = [(f.title, format_value(value(results, f), f.fmt)) for f in SCHEMA
                     if value(results, f) is not None]
    try:
        config = json.dumps(run.config.to_dict(), indent=2)
    except Exception:  # noqa: BLE001 - a run without a readable config still gets its page
        config = "(no readable configuration)"
    stills = "".join(f'<figure><img src="{n}" alt="{html.escape(t)}"><figcaption>{html.escape(t)}</figcaption></figure>'
                     for n, t, _ in STILLS)
    figs = "".join(f'<figure><img src="{n}" alt="{html.escape(t)}"><figcaption>{html.escape(t)}</figcaption></figure>'
                   for n, t in FIGURES if n in figures)
    page = f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>{html.escape(out.name)}: taichi-pile run</title>
<style>
body {{ font-family: sans-serif; margin: 1.5em auto; max-width: 1000px; color: #222; }}
figure {{ display: inline-block; margin: 0.5em; vertical-align: top; }}
img, video {{ max-width: 100%; border: 1px solid #ccc; }}
table {{ border-collapse: collapse; }} th, td {{ padding: 2px 10px; border-bottom: 1px solid #ddd; text-align: left; }}
pre {{ background: #f5f5f0; padding: 0.8em; overflow-x: auto; }}
</style></head>
<body>
<h1>{html.escape(out.name)}</h1>
<h2>Movie</h2>
<video src="{MOVIE}" controls muted preload="metadata" width="{width}"></video>
<p>Events are lit up while they happen, one colour per kind; the strip at the bottom marks
the events of the whole run and where the movie is. The inset shows the drop column.</p>
<h2>Stills</h2>
{stills}
<h2>Summary</h2>
{_table((label, summary.get(key, "-")) for key, label in SUMMARY_KEYS)}
<h2>Analysis</h2>
{_table(analysis_rows)}
<h2>Figures</h2>
{figs}
<h2>Configuration</h2>
<pre>{html.escape(config)}</pre>
{SELF_CHECK}
</body></html>
"""
    page_path = out / "report.html"
    write_text_atomic(page_path, page)
    bar.close("report.html")
    return page_path
