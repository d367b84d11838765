"""How additive is the road's effect on DIF_u over a speed range?

For R random roads (seeds) and a grid of speeds, runs `vbi-worker simulate` on the Pirton Lane
scenario, takes each road's effect at a speed (its DIF_u minus the mean over roads at that speed)
and correlates the effects at every pair of speeds over the roads. Prints the mean correlation
binned by the difference of the two crossing times (span / speed), as JSON.

    python3 examples/python/crossing_time_correlation.py [--roads 200] [--worker vbi-worker]
"""
import argparse, copy, json, subprocess, sys, pathlib, tempfile
import numpy as np

here = pathlib.Path(__file__).resolve().parents[2]
p = argparse.ArgumentParser()
p.add_argument("--roads", type=int, default=200)
p.add_argument("--speeds", type=int, default=27, help="evenly spaced from 10 to 36 m/s")
p.add_argument("--worker", default="vbi-worker")
a = p.parse_args()

base = json.load(open(here / "examples/scenario-pirton-lane.json"))
span = base["bridge"]["span"]
speeds = np.linspace(10.0, 36.0, a.speeds)
dif = np.empty((a.roads, len(speeds)))
scenario = pathlib.Path(tempfile.mkdtemp()) / "scenario.json"
for r in range(a.roads):
    for j, v in enumerate(speeds):
        s = copy.deepcopy(base)
        s["road"]["seed"] = r + 1
        s["speed"] = float(v)
        scenario.write_text(json.dumps(s))
        out = subprocess.run([a.worker, "simulate", str(scenario)], capture_output=True, text=True, check=True)
        dif[r, j] = json.loads(out.stdout)["dif_displacement"]
    print(f"road {r + 1}/{a.roads}", file=sys.stderr)

effect = dif - dif.mean(axis=0)
corr = np.corrcoef(effect.T)
t = span / speeds
bins = [(0.0, 0.1), (0.1, 0.2), (0.2, 0.3), (0.3, 0.5), (0.5, 1.0), (1.0, 3.0)]
rows = []
for lo, hi in bins:
    vals = [corr[i, j] for i in range(len(speeds)) for j in range(i + 1, len(speeds)) if lo <= abs(t[i] - t[j]) < hi]
    if vals:
        rows.append({"crossing_time_difference_s": [lo, hi], "pairs": len(vals), "mean_correlation": float(np.mean(vals))})
print(json.dumps({"roads": a.roads, "speeds_m_s": [float(speeds[0]), float(speeds[-1]), len(speeds)],
                  "span_m": span, "crossing_time_range_s": [float(t.min()), float(t.max())], "bins": rows}, indent=1))
