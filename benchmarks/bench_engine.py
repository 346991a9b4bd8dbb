"""Print the engine's disc-steps per second on a dense settled bed (N = 1e4, 1e5, 1e6; serial and
parallel kernels), free flight, and with --paper the paper's 600-disc run whole.

    python benchmarks/bench_engine.py [--sizes 10000,100000] [--profile] [--paper]   (= taichi-pile bench)
"""

from taichi_pile.experiments.bench import main

if __name__ == "__main__":
    raise SystemExit(main())
