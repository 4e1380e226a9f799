"""The grouped arguments of the walk kernels, by name (a plain tuple in the same order works
too: the kernels unpack them by position, once per call)."""
from collections import namedtuple

# regular bins from (x0, z0) with spacings (hx, hz); a polar or axisymmetric grid uses
# (r0, 0, hr, hθ) or (r0, 0, hr, hz)
Bins = namedtuple("Bins", ["x0", "z0", "hx", "hz"])
# a field of unit drift vectors on nodes (field[i, j] = (d_x, d_z)) from (x0, z0), spacings
# (hx, hz); a 1×1 field is a constant
DriftField = namedtuple("DriftField", ["field", "x0", "z0", "hx", "hz"])
# a table of per-node values on a uniform grid from ``origin`` with ``spacing``
Table = namedtuple("Table", ["values", "origin", "spacing"])
# a cylinder r_in < r < r_out filled to ``height``
Cylinder = namedtuple("Cylinder", ["r_in", "r_out", "height"])
# what a walk with tracers needs of them (``physics.tracers.tracer_arguments``)
TracerArgs = namedtuple("TracerArgs", ["tracers", "cells", "influence", "tsums", "samples",
                                       "sample_interval"])
