"""Print the engine's disc-steps per second (N = 600, 10,000, 100,000; serial and parallel
kernels) and, with --paper, the wall time of the paper's 600-disc run.

    python benchmarks/bench_engine.py [--quick] [--paper]     (same as `taichi-pile bench`)
"""

from taichi_pile.experiments.bench import main

if __name__ == "__main__":
    raise SystemExit(main())
