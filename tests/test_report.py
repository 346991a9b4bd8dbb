"""report.html opened in headless Chromium: no console errors, the video has a duration, every
image has a natural size."""

import re
import shutil
import subprocess

import pytest

from taichi_pile.viz.report import MOVIE, write_report

from test_movie import heap, write_heap_run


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
    run = write_heap_run(tmp_path_factory.mktemp("report") / "heap", heap(16, 5))
    return write_report(run, width=320)


def test_report_opens_in_a_browser(report):
    assert report.name == "report.html" and (report.parent / MOVIE).stat().st_size > 0
    text = report.read_text()
    assert "http://" not in text and "https://" not in text  # self-contained
    attrs, console = open_in_chromium(report)
    assert console == []
    assert attrs.get("checked") == "true"
    assert float(attrs["video-duration"]) > 0
    assert attrs["images-ok"] == "true" and int(attrs["images"]) >= 6


def test_the_browser_check_sees_broken_pages(report):
    broken = report.parent / "broken.html"
    text = report.read_text().replace('src="report_order.png"', 'src="missing.png"')
    text = text.replace(f'src="{MOVIE}"', 'src="missing.mp4"').replace("<h1>", "<script>nope();</script><h1>")
    broken.write_text(text)
    attrs, console = open_in_chromium(broken)
    assert console and attrs["images-ok"] == "false" and attrs["video-duration"] in ("error", "NaN")
