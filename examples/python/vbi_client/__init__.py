"""vbi_client: a small Python client of the vbi service.

    from vbi_client import Client
    client = Client("http://127.0.0.1:8080")
    study = client.submit(definition)
    client.wait(study["id"], progress=lambda s: print(s["progress"]["percent"]))
    indices = client.indices_frame(client.results(study["id"]))
    export = client.export_frames(study["id"])   # problem, and X, Y per phase set

HTTP with the standard library only; pandas for the frames.
"""

from .client import EXPORT_FORMATS, EXPORT_INPUTS, FINISHED, Client, VbiError
from .frames import ExportFrames, PhaseSetFrames, indices_frame, read_export_csv

__all__ = ["Client", "VbiError", "ExportFrames", "PhaseSetFrames", "indices_frame",
           "read_export_csv", "EXPORT_FORMATS", "EXPORT_INPUTS", "FINISHED"]
