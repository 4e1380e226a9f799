"""Loops that only draw random numbers: the speed bound for the walk kernels."""
from .jit import kernel


@kernel
def draw_like_box_walk(rng, n_spots, n_steps):
    """One uniform per spot and two normals per step, as ``walk_box_seed_rule`` draws."""
    total = 0.0
    for _ in range(n_spots):
        total += rng.random()
    for _ in range(n_steps):
        total += rng.standard_normal() + rng.standard_normal()
    return total
