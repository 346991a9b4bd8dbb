"""Files: atomic writes, snapshots and frames, run directories, TOML."""
