"""Experiments built on the engine: the paper's deposition, parameter sweeps, benchmarks."""
