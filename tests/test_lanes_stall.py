"""Two lanes that the runtime does not run side by side fail loudly instead of hanging
(engine/lanes.py SPIN_LIMIT): here Taichi's pool has one thread, so the two tasks of the lanes'
loop run one after the other and lane 0 waits at its first meeting for a lane 1 that has not
started. A subprocess: the test session's runtime has two threads."""

import subprocess
import sys
import textwrap

SCRIPT = textwrap.dedent("""
    import numpy as np, taichi_pile as tp
    from taichi_pile.engine.lanes import LANES_FROM
    tp.init(threads=1)
    n = LANES_FROM
    sim = tp.Simulation(tp.Config().replace(deposition={"n_discs": n}, numerics={"kernel_mode": "serial"}))
    k = np.arange(n)
    sim.add_discs(np.c_[(k % 40) * 0.06, 0.03 + (k // 40) * 0.06], np.full(n, 0.02))
    sim.lanes.spin_limit[None] = 100_000  # a few ms of spinning instead of a minute
    sim.lane_threads = 2
    sim.stepper._lanes_can_pair = lambda: True  # as on a machine with two CPUs for the lanes
    try:
        sim.advance(50)
    except tp.SimulationError as e:
        print("REFUSED", e)
    else:
        print("STEPPED", sim.step_count)
""")


def test_lanes_that_do_not_meet_raise_instead_of_hanging():
    out = subprocess.run([sys.executable, "-c", SCRIPT], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    line = next(line for line in out.stdout.splitlines() if line.startswith(("REFUSED", "STEPPED")))
    assert line.startswith("REFUSED") and "lanes did not meet" in line and "lane_threads = 1" in line
