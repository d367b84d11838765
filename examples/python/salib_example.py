"""Notebook-style example of the vbi Python client: submit a small study, watch it, load its
results and its SALib export into pandas, and re-analyse the export with SALib's
``sobol.analyze``, printing SALib's indices beside the server's.

    pip install './examples/python[salib]'
    vbi-server --database vbi.sqlite &             # or cargo run --release -p vbi-server
    python examples/python/salib_example.py [--server URL] [--study FILE] [--json-out FILE]

The server's indices are SALib's estimators on each phase set's outputs, averaged over the
phase sets (docs/statistics.md §3, §4), so SALib run on the export gives them back: the last
column is the largest difference, of the order of 1e-16.
"""

import argparse
import json
import sys

import numpy as np
import pandas as pd
from SALib.analyze import sobol
from SALib.util import extract_group_names

from vbi_client import Client

# A grouped G-function (Saltelli's benchmark): g1 = {x1, x2}, g2 = {x3, x4}, rest = {x5, x6}.
STUDY = {
    "name": "Python example: grouped G-function",
    "model": {"kind": "g_function", "a": [0.0, 0.5, 3.0, 9.0, 99.0, 99.0],
              "groups": [[0, 1], [2, 3]]},
    "samples": 1024,
    "phase_sets": 2,
    "second_order": False,
    "seed": 1,
}

# %% Arguments: the server, the study, where to write what was printed (for tests).
parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("--server", default="http://127.0.0.1:8080")
parser.add_argument("--token", default=None, help="client token (needed off loopback)")
parser.add_argument("--study", default=None, help="a study definition file (default: above)")
parser.add_argument("--json-out", default=None,
                    help="also write the indices frame and SALib's indices to this JSON file")
args = parser.parse_args()
definition = STUDY
if args.study:
    with open(args.study, encoding="utf-8") as f:
        definition = json.load(f)

# %% Submit and wait, with a one-line progress report.
client = Client(args.server, token=args.token)
study = client.submit(definition)
print(f"submitted {study['id']}: {study['progress']['runs_total']} runs")


def report(status):
    p = status["progress"]
    eta = "-" if p.get("eta_seconds") is None else f"{p['eta_seconds']:.0f} s"
    print(f"\r{status['state']:>10} {p['percent']:5.1f} % {p['runs_per_second']:9.1f} runs/s "
          f"ETA {eta}", end="", file=sys.stderr, flush=True)


final = client.wait(study["id"], progress=report, poll_seconds=0.2)
print(file=sys.stderr)
if final["state"] != "succeeded":
    sys.exit(f"study {final['state']}: {final.get('error')}")

# %% The server's indices: one row per output and group.
results = client.results(study["id"])
indices = client.indices_frame(results)

# %% The export: SALib's problem, and X and Y per phase set as DataFrames.
export = client.export_frames(study["id"])
groups = [str(g) for g in extract_group_names(export.problem)[0]]
print(f"export: {len(export.phase_sets)} phase sets of {len(export.phase_sets[0].y)} runs, "
      f"inputs {list(export.phase_sets[0].x.columns)}, groups {groups}")

# %% SALib on each phase set's outputs, then the mean over phase sets, as the server does.
salib = []
for ps in export.phase_sets:
    for output in export.outputs:
        si = sobol.analyze(export.problem, ps.y[output].to_numpy(),
                           calc_second_order=export.second_order, num_resamples=100, seed=1)
        for g, name in enumerate(groups):
            salib.append({"phase_set": ps.phase_set, "output": output, "group": name,
                          "S1": float(si["S1"][g]), "ST": float(si["ST"][g])})
per_set = pd.DataFrame(salib)
mean = per_set.groupby(["output", "group"], sort=False)[["S1", "ST"]].mean()

# %% Side by side.
table = pd.DataFrame({
    "S1 server": indices["S1"], "S1 SALib": mean["S1"],
    "ST server": indices["ST"], "ST SALib": mean["ST"],
})
table["max |diff|"] = np.maximum((table["S1 server"] - table["S1 SALib"]).abs(),
                                 (table["ST server"] - table["ST SALib"]).abs())
with pd.option_context("display.float_format", "{:.6f}".format, "display.width", 120):
    print(table.to_string(formatters={"max |diff|": "{:.1e}".format}))

if args.json_out:
    with open(args.json_out, "w", encoding="utf-8") as f:
        json.dump({
            "study_id": study["id"],
            "indices": indices.reset_index().to_dict(orient="records"),
            "salib": salib,
            "export": {"phase_sets": [ps.phase_set for ps in export.phase_sets],
                       "runs": [len(ps.y) for ps in export.phase_sets],
                       "first_x": export.phase_sets[0].x.iloc[0].tolist(),
                       "first_y": {o: float(export.phase_sets[0].y[o].iloc[0])
                                   for o in export.outputs}},
        }, f)
