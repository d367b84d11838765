#!/usr/bin/env python3
"""Regenerates the golden outputs of `vbi-worker simulate` for every *.scenario.json here.

Run only on purpose (when an output changes by design, say why in the commit):
    python3 worker/tests/golden/make_golden.py target/debug/vbi-worker
"""
import json, os, subprocess, sys, tempfile

EVERY = 97  # keep the header and every 97th row of the time histories
here = os.path.dirname(os.path.abspath(__file__))
exe = sys.argv[1]
DECOMPOSE = {"truck-coupled-classA-25", "moving-forces-classA-20", "sprung-mass-classA-25"}
for f in sorted(os.listdir(here)):
    if not f.endswith(".scenario.json"):
        continue
    name = f[: -len(".scenario.json")]
    with tempfile.TemporaryDirectory() as tmp:
        hist, dec = os.path.join(tmp, "h.csv"), os.path.join(tmp, "d.csv")
        cmd = [exe, "simulate", os.path.join(here, f), "--history", hist]
        if name in DECOMPOSE:
            cmd += ["--decomposition", dec]
        out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
        def sample(p):
            lines = open(p).read().splitlines()
            return [lines[0]] + lines[1::EVERY]
        golden = {"summary": json.loads(out), "history_every": EVERY, "history": sample(hist)}
        if name in DECOMPOSE:
            golden["decomposition"] = sample(dec)
    with open(os.path.join(here, name + ".golden.json"), "w") as g:
        json.dump(golden, g, indent=1)
        g.write("\n")
    print(name, golden["summary"].get("steps"))
