"""examples/reproduce_results.py in its small form: a real run of both piles (a few discs, one
seed), the table written to a markdown file and between the markers of a README, with its rows
and finite numbers. It checks that the script works, not the numbers."""

import importlib.util
import json
import math
import re
from pathlib import Path

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "reproduce_results.py"


def load_example():
    spec = importlib.util.spec_from_file_location("reproduce_results", EXAMPLE)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_small_form_writes_the_table(tmp_path):
    rr = load_example()
    readme = tmp_path / "README.md"
    readme.write_text(f"# title\n\nbefore\n\n{rr.BEGIN}\n| old | table |\n{rr.END}\n\nafter\n")
    md = tmp_path / "table.md"
    assert rr.main(["--small", "--out", str(tmp_path / "runs"), "--markdown", str(md), "--readme", str(readme)]) == 0

    text = md.read_text()
    lines = [ln for ln in text.splitlines() if ln.startswith("|")]
    assert lines[0] == f"| {rr.SMALL_DISCS} discs, seed 0 | monodisperse (3 cm) | polydisperse (1.5-5 cm) |"
    assert [ln.split(" | ")[0].lstrip("| ") for ln in lines[2:]] == [name for name, _ in rr.ROWS]
    assert "taichi-pile " in text and "1 seed each" in text and "min of wall time" in text

    # the README: the old table replaced by the new one, everything around it kept
    new = readme.read_text()
    assert "| old | table |" not in new
    assert new.startswith("# title\n\nbefore\n\n" + rr.BEGIN + "\n" + text)
    assert new.endswith(rr.END + "\n\nafter\n")

    # every run's numbers finite; the table's cells are those numbers
    summary = json.loads((tmp_path / "runs" / "results.json").read_text())
    assert set(summary["runs"]) == {"mono_s0", "poly_s0"} and summary["seeds"] == 1
    for key, nums in summary["runs"].items():
        for k in ("angle_left", "angle_right", "angle_mean", "packing", "psi6", "load_over_weight"):
            assert nums[k] is not None and math.isfinite(nums[k]), (key, k, nums[k])
        assert 0 < nums["angle_left"] < 90 and 0 < nums["angle_right"] < 90
        assert 0.5 < nums["packing"] < 0.91 and 0 <= nums["psi6"] <= 1
        assert 0.5 < nums["load_over_weight"] < 1.5  # a settled pile's floor carries about its weight
        assert isinstance(nums["rearrangements"], int)
    row = next(ln for ln in lines if ln.startswith("| angle of repose, left / right"))
    cells = row.split(" | ")[1:]
    for cell, kind in zip(cells, ("mono", "poly")):
        left, right = (float(v) for v in re.findall(r"-?\d+\.\d", cell))
        assert left == round(summary["runs"][f"{kind}_s0"]["angle_left"], 1)
        assert right == round(summary["runs"][f"{kind}_s0"]["angle_right"], 1)

    # a second call reuses the complete run directories: the same numbers
    again = tmp_path / "again.md"
    assert rr.main(["--small", "--out", str(tmp_path / "runs"), "--markdown", str(again), "--readme", "none",
                    "--no-events"]) == 0
    assert again.read_text().splitlines()[:4] == text.splitlines()[:4]


def test_spread_is_the_sample_standard_deviation():
    rr = load_example()
    s = rr.stats([1.0, 2.0, 3.0, None, float("nan")])
    assert s["n"] == 3 and s["mean"] == 2.0 and s["std"] == 1.0 and (s["min"], s["max"]) == (1.0, 3.0)
    assert rr.fmt(s, ".1f") == "2.0 ± 1.0"
    assert rr.fmt(rr.stats([4.0]), ".1f") == "4.0"  # one seed: no spread
    assert rr.peaks_text([[60, 120], [59, 121], [61, 119]]) == "60, 120 deg (3/3 seeds)"
    assert rr.peaks_text([[60], [], [90]]) == "60 (1/3), 90 (1/3) deg (seeds with the peak); none in 1/3"
    assert rr.peaks_text([[], []]) == "none (2/2 seeds)"
