"""numba kernels of mcspot: plain arrays and scalars in, arrays out.

No configuration objects, no I/O, no printing. Installed as ``mcspot.kernels``.
"""
from .steps import (drift_direction, mcp_drift_direction, seed_rule_moment_field,
                    seed_rule_moments, seed_rule_step, slipline_choice, slipline_rule_moments,
                    slipline_rule_step)
from . import bench
from .walk2d import bin_index, reflect_into, walk_box_seed_rule

__all__ = ["drift_direction", "mcp_drift_direction", "seed_rule_moment_field",
           "seed_rule_moments", "seed_rule_step", "slipline_choice", "slipline_rule_moments",
           "slipline_rule_step",
           "bin_index", "reflect_into", "walk_box_seed_rule"]
