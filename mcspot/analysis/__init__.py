"""Reading results: Monte Carlo against continuum, and the figures of a result file."""
