"""report.html opened in headless Chromium: no console errors, the video has a duration, every
image has a natural size."""

import re
import shutil
import subprocess

import pytest

from taichi_pile.viz.report import MOVIE, POSTER, SECTIONS, write_report

from test_movie import heap


def open_in_chromium(page):
    """(body attributes after the page script ran, console lines) of `page` in headless Chromium."""
    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    assert chromium, "chromium is needed (apt-get install chromium)"
    res = subprocess.run([chromium, "--headless", "--disable-gpu", "--no-sandbox", "--enable-logging=stderr",
                          "--v=0", "--virtual-time-budget=20000", "--dump-dom", page.resolve().as_uri()],
                         capture_output=True, text=True, timeout=120)
    body = re.search(r"<body([^>]*)>", res.stdout)
    attrs = dict(re.findall(r'data-([\w-]+)="([^"]*)"', body.group(1))) if body else {}
    console = [line for line in res.stderr.splitlines() if ":CONSOLE" in line]
    return attrs, console


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    """The report of a real (tiny) deposition: manifest, summary and time series as a run writes them."""
    import taichi_pile as tp
    from conftest import config

    cfg = config(deposition={"n_discs": 14, "drop_point": [0.0, 0.3], "interval": 0.05, "jitter": 0.02,
                             "diameters": {"min": 0.02, "max": 0.04}},
                 output={"snapshot_every": 0.05, "movie": False})
    run = tp.deposit(cfg, out=tmp_path_factory.mktemp("report") / "tiny", progress=False)
    return write_report(run, width=320)


def test_report_opens_in_a_browser(report):
    assert report.name == "report.html" and (report.parent / MOVIE).stat().st_size > 0
    text = report.read_text()
    assert "http://" not in text and "https://" not in text  # self-contained
    attrs, console = open_in_chromium(report)
    assert console == []
    assert attrs.get("checked") == "true"
    assert float(attrs["video-duration"]) > 0
    assert attrs["images-ok"] == "true" and int(attrs["images"]) >= 9
    assert attrs["sections"].split() == list(SECTIONS)  # every section, in order


def test_every_reference_of_the_page_is_a_file_beside_it(report):
    text = report.read_text()
    refs = set(re.findall(r'(?:src|poster|href)="([^"]+)"', text))
    assert {MOVIE, POSTER, "report_timeseries.png", "timeseries.csv"} <= refs
    assert all((report.parent / r).is_file() for r in refs), refs
    assert 'poster="report_order.png"' in text  # the final pile, not the blank first frame


def test_the_page_says_what_a_colleague_needs(report):
    import html as html_lib

    text = re.sub(r"<script>.*?</script>", "", html_lib.unescape(report.read_text()), flags=re.S)
    assert not re.findall(r"\b(?:null|None|nan|NaN)\b", text)
    # numbers rounded: no float written with a dozen digits
    assert not re.search(r"\d\.\d{7,}", text)
    # the events table names every kind, "other" too; the parameters mark the non-defaults
    for kind in ("surface avalanche", "internal landslide", "internal rearrangement", "crater", "other"):
        assert f"<th>{kind}</th>" in text
    assert '<tr class="changed"><th>deposition.n_discs</th><td>14</td><td>600</td></tr>' in text
    assert "<th>material.mu_s</th><td>0.5</td><td></td>" in text  # a default: not marked
    provenance = text[text.index('<section id="provenance">'):]
    for label in ("taichi-pile", "Taichi", "run started", "machine", "platform", "arch", "seed", "wall time (s)"):
        assert f"<th>{label}</th>" in provenance, label
    assert "<th>Taichi</th><td>1.7." in provenance and "<th>arch</th><td>cpu</td>" in provenance


def test_the_time_series_figure_has_labelled_axes(report):
    import numpy as np

    import taichi_pile as tp
    from taichi_pile.analysis.timeseries import COLUMNS
    from taichi_pile.viz.figures import timeseries_figure

    ts = tp.load_run(report.parent).timeseries
    axes = timeseries_figure(ts).axes
    assert len(axes) == 9
    ylabels = [ax.get_ylabel() for ax in axes]
    assert ylabels[:3] == ["energy (J)", "length (m)", "angle of repose (deg)"] and all(ylabels)
    assert [ax.get_xlabel() for ax in axes[-3:]] == ["time (s)"] * 3
    plotted = [line.get_label() for ax in axes for line in ax.get_lines()]
    assert sorted(plotted) == sorted(label for name, _, label in COLUMNS if name != "time")  # every column, once
    energy = axes[0].get_lines()[0]
    assert np.array_equal(energy.get_xdata(), ts["time"]) and np.array_equal(energy.get_ydata(), ts["kinetic_energy"])


def test_the_landed_still_shows_a_slide(tmp_path):
    """A heap whose top row slid 2 radii to the right after landing: the landed still lights
    those discs at the top of the scale and leaves the rest at the bottom."""
    import numpy as np

    from test_movie import R
    from test_render import make_contacts, make_snapshot
    from taichi_pile.io.rundir import RunWriter
    from taichi_pile.viz.report import landed_positions

    import taichi_pile as tp

    pos = heap(8, 3)
    cfg = tp.Config().replace(deposition={"n_discs": len(pos), "diameters": {"distribution": "mono", "value": 2 * R}})
    writer = RunWriter(tmp_path / "slid", {"config": cfg.to_dict()})
    contacts = make_contacts([(m, -1) for m in range(len(pos))], [1.0] * len(pos))
    writer.add_frame(make_snapshot(pos, [R] * len(pos), time=0.0, contacts=contacts))
    slid = pos.copy()
    top = pos[:, 1] > pos[:, 1].max() - 0.1 * R
    slid[top, 0] += 2 * R
    final = make_snapshot(slid, [R] * len(pos), time=1.0, contacts=contacts)
    writer.add_frame(final)
    writer.finish(final, {"wall_time": 0.0})
    run = tp.load_run(tmp_path / "slid")
    moved = np.hypot(*(run.final.position - landed_positions(run)).T)
    assert np.allclose(moved[top], 2 * R) and np.allclose(moved[~top], 0.0)


def test_single_file_report_embeds_everything(report):
    from taichi_pile.viz.report import write_report as write
    import taichi_pile as tp

    single = write(tp.load_run(report.parent), width=320, single_file=True)
    assert single.name == "report_single.html"
    text = single.read_text()
    refs = re.findall(r'(?:src|poster)="([^"]+)"', text)
    assert refs and all(r.startswith("data:") for r in refs)
    assert len(text) > (report.parent / MOVIE).stat().st_size  # the movie is in it
    copy = single.parent.parent / "alone.html"  # away from the run directory's files
    copy.write_text(text)
    attrs, console = open_in_chromium(copy)
    assert console == [] and attrs["images-ok"] == "true" and float(attrs["video-duration"]) > 0
    assert attrs["sections"].split() == list(SECTIONS)


def test_the_browser_check_sees_broken_pages(report):
    broken = report.parent / "broken.html"
    text = report.read_text().replace('src="report_order.png"', 'src="missing.png"')
    text = text.replace(f'src="{MOVIE}"', 'src="missing.mp4"').replace("<h1>", "<script>nope();</script><h1>")
    broken.write_text(text)
    attrs, console = open_in_chromium(broken)
    assert console and attrs["images-ok"] == "false" and attrs["video-duration"] in ("error", "NaN")
