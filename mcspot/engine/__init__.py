"""The run engine: realizations, ensembles on an injected executor, runs with checkpoints and resume, adaptive stopping, sweeps and merges."""
