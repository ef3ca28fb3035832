"""Tables of docs/finishing-study.md from the sweeps' results.csv: per (shaft speed, phase) the mean over
the seeds and half their range, and the stiff runs against the soft ones at the same phases."""
import csv
import statistics as st
import sys
from collections import defaultdict

main, stiff = sys.argv[1], sys.argv[2]
M = [("ring.impact_energy_per_area_j_m2", "impact energy [J/m^2]", 1.0),
     ("ring.sliding_work_per_area_j_m2", "sliding work [J/m^2]", 1.0),
     ("ring.mean_pressure_pa", "mean pressure [Pa]", 1.0),
     ("ring.energy_per_area_cov", "CoV", 1.0),
     ("ring.low_intensity_area_fraction", "area < 10 % of mean", 1.0),
     ("circulation_m_s", "circulation [mm/s]", 1e3),
     ("tilt_x_rad", "tilt x [mrad]", 1e3)]


def groups(path, keys):
    g = defaultdict(list)
    for r in csv.DictReader(open(path)):
        if r["status"] == "completed":
            g[tuple(float(r[k]) for k in keys)].append(r)
    return g


def cell(rows, key, scale):
    xs = [float(r[key]) * scale for r in rows]
    return f"{st.mean(xs):.3g} ± {(max(xs) - min(xs)) / 2:.2g}"


g = groups(main, ["drive.omega", "drive.phase_deg"])
print("| shaft speed [rad/s] | phase [deg] | " + " | ".join(m[1] for m in M) + " |")
print("|---|---|" + "---|" * len(M))
for (w, p), rows in sorted(g.items()):
    print(f"| {w:g} | {p:g} | " + " | ".join(cell(rows, k, s) for k, _, s in M) + " |")
print()
gs = groups(stiff, ["drive.phase_deg"])
print("| phase [deg] | quantity | E = 1e8 Pa | E = 1e9 Pa | stiff / soft |")
print("|---|---|---|---|---|")
for (p,), rows in sorted(gs.items()):
    soft = g.get((146.9, p), [])
    for k, name, s in M[:6]:
        a = st.mean(float(r[k]) * s for r in soft) if soft else float("nan")
        b = st.mean(float(r[k]) * s for r in rows)
        print(f"| {p:g} | {name} | {a:.3g} | {b:.3g} | {b / a:.3f} |")
