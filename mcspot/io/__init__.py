"""Result files: HDF5, self-describing, with tracer trajectories in H5MD layout."""
