"""The documents of the vbi service as pandas DataFrames: a study's Sobol' indices (per output
and group, with their confidence half-widths) and its SALib export (per phase set, the inputs X
and the outputs Y in SALib's row order).

Numbers are read with pandas' ``round_trip`` float parser, so every value equals the server's
``f64`` bit for bit (the server writes each in Rust's shortest round-trip form).
"""

from __future__ import annotations

from typing import IO, Any, Dict, List, NamedTuple

import pandas as pd

#: The columns of :func:`indices_frame`.
INDEX_COLUMNS = ["S1", "S1_conf", "ST", "ST_conf"]

#: The leading columns of the CSV export, before the inputs and the outputs.
RUN_COLUMNS = ["phase_set", "row", "run"]


def indices_frame(results: Dict[str, Any]) -> pd.DataFrame:
    """The Sobol' indices of a sensitivity study's results document: one row per output and
    group (indexed by both, in the document's order) with ``S1``, ``S1_conf``, ``ST`` and
    ``ST_conf`` (the mean over phase sets and SALib's bootstrap half-widths). A speed sweep has
    no indices: :class:`ValueError`."""
    if results.get("kind") == "speed_sweep":
        raise ValueError("a speed sweep's results have critical ratios, not Sobol' indices")
    records = []
    for output, block in results.get("outputs", {}).items():
        for group in block.get("groups", []):
            records.append([output, group["name"]] + [group.get(k) for k in INDEX_COLUMNS])
    frame = pd.DataFrame(records, columns=["output", "group"] + INDEX_COLUMNS)
    return frame.set_index(["output", "group"])


class PhaseSetFrames(NamedTuple):
    """One phase set of an export: its index, the inputs ``x`` (one column per problem
    variable, per group, or none, as the export's ``inputs`` chose) and the outputs ``y`` (one column per output), one row per run in SALib's order,
    indexed by base ``row`` and ``run`` label (``A``, ``AB_g``, [``BA_g``], ``B``)."""

    phase_set: int
    x: pd.DataFrame
    y: pd.DataFrame


class ExportFrames(NamedTuple):
    """A study's export as frames: SALib's ``problem`` dictionary, ``second_order`` (whether
    the rows hold ``BA_g``), the ``outputs`` and one :class:`PhaseSetFrames` per complete phase
    set, in order."""

    problem: Dict[str, Any]
    second_order: bool
    outputs: List[str]
    phase_sets: List[PhaseSetFrames]


def exact_floats() -> Dict[str, Any]:
    """The ``read_csv`` options that read every float back exactly: ``float_precision=
    "round_trip"`` before pandas 3, which reads exactly by default and deprecates the option."""
    return {"float_precision": "round_trip"} if int(pd.__version__.split(".")[0]) < 3 else {}


def read_export_csv(stream: IO[bytes], inputs: List[str], outputs: List[str]
                    ) -> List[PhaseSetFrames]:
    """The phase sets of a CSV export read from ``stream``, its inputs and outputs named by
    ``inputs`` and ``outputs`` (the export's head)."""
    frame = pd.read_csv(stream, **exact_floats(),
                        dtype={"phase_set": "int64", "row": "int64", "run": str})
    expected = RUN_COLUMNS + list(inputs) + list(outputs)
    if list(frame.columns) != expected:
        raise ValueError(f"the CSV export's columns are {list(frame.columns)}, not {expected}")
    sets = []
    for phase_set, part in frame.groupby("phase_set", sort=True):
        part = part.set_index(["row", "run"])
        sets.append(PhaseSetFrames(int(phase_set), part[list(inputs)], part[list(outputs)]))
    return sets
