"""Couette decay length of u_theta against the spot step, one row per sweep point.
Usage: python sweep_decay_length.py SWEEP_FOLDER OUT.png"""
import sys
from matplotlib.figure import Figure
import mcspot

folder, png = sys.argv[1], sys.argv[2]
rows = [(values["spot.step"], r.analysis["decay_length"], r.analysis["decay_length_sem"],
         r.analysis["continuum_decay_length"]) for values, r in mcspot.open_sweep(folder)]
print(f"{'step':>6} {'decay_length':>12} {'sem':>8} {'continuum':>9}")
for row in rows:
    print(f"{row[0]:6g} {row[1]:12.4f} {row[2]:8.4f} {row[3]:9.4f}")
step, length, sem, continuum = zip(*rows)
ax = (fig := Figure(figsize=(5, 3.5), layout="constrained")).subplots()
ax.errorbar(step, length, yerr=sem, fmt="o", label="Monte Carlo")
ax.plot(step, continuum, "k-", label="continuum")
ax.set(xlabel="spot step L (d)", ylabel="u_θ decay length (d)")
ax.legend()
fig.savefig(png, dpi=120)
