"""The engine: Taichi fields and kernels of one world of discs. It knows no files."""
