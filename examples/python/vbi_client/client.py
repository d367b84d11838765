"""The HTTP side of the vbi client: submit a study, read its status, wait for it, fetch its
results and stream its SALib export (JSON or CSV; every input, one per group or none; gzip on
the wire; its size asked first) over the standard library's ``urllib``; the indices and the export as pandas DataFrames (``frames``).

Every refusal of the server (an ``application/problem+json`` answer) is raised as
:class:`VbiError` carrying the problem's ``detail`` and its field ``errors``.
"""

from __future__ import annotations

import gzip
import json
import time
import urllib.error
import urllib.parse
import urllib.request
from typing import IO, Any, Callable, Dict, List, Optional

from . import frames

#: States after which a study no longer changes.
FINISHED = ("succeeded", "failed", "cancelled")

#: The formats of ``GET /v1/studies/{id}/export``.
EXPORT_FORMATS = ("json", "csv")

#: The choices of inputs of ``GET /v1/studies/{id}/export``: every input of every run (Table
#: IV: 711 a run, hundreds of MB), one column per group, or none (the outputs alone, which with
#: the problem is all ``sobol.analyze`` needs).
EXPORT_INPUTS = ("all", "groups", "none")


class VbiError(Exception):
    """A request the server refused (or could not be made): the HTTP ``status`` (0 when no
    answer came), the problem document (``problem``, a dict, empty when the body was not one),
    its ``detail`` and its field ``errors`` (``[{"field": ..., "message": ...}]``)."""

    def __init__(self, status: int, problem: Dict[str, Any], fallback: str = ""):
        self.status = status
        self.problem = problem
        self.detail = problem.get("detail") or fallback
        self.errors: List[Dict[str, str]] = list(problem.get("errors") or [])
        lines = [f"HTTP {status}: {self.detail}" if status else self.detail]
        lines += [f"  {e.get('field')}: {e.get('message')}" for e in self.errors]
        super().__init__("\n".join(lines))


class Client:
    """A client of one vbi server.

    ``base_url`` is the server's address (``http://127.0.0.1:8080``); ``token`` the client
    token that submissions need off loopback (sent as ``Authorization: Bearer``); ``timeout``
    the seconds one request may take.
    """

    def __init__(self, base_url: str = "http://127.0.0.1:8080", token: Optional[str] = None,
                 timeout: float = 60.0):
        self.base_url = base_url.rstrip("/")
        self.token = token
        self.timeout = timeout

    # --- the requests -------------------------------------------------------------------

    def _open(self, method: str, path: str, body: Optional[bytes] = None,
              headers: Optional[Dict[str, str]] = None):
        """The open response of ``method path``; a problem answer raises :class:`VbiError`."""
        request = urllib.request.Request(self.base_url + path, data=body, method=method)
        for name, value in (headers or {}).items():
            request.add_header(name, value)
        if body is not None:
            request.add_header("Content-Type", "application/json")
        if self.token:
            request.add_header("Authorization", f"Bearer {self.token}")
        try:
            return urllib.request.urlopen(request, timeout=self.timeout)
        except urllib.error.HTTPError as e:
            text = e.read().decode("utf-8", "replace")
            try:
                problem = json.loads(text)
            except ValueError:
                problem = {}
            if not isinstance(problem, dict):
                problem = {}
            raise VbiError(e.code, problem, text or e.reason) from None
        except urllib.error.URLError as e:
            raise VbiError(0, {}, f"cannot reach {self.base_url}: {e.reason}") from None

    def _json(self, method: str, path: str, body: Optional[bytes] = None,
              headers: Optional[Dict[str, str]] = None) -> Any:
        with self._open(method, path, body, headers) as response:
            return json.load(response)

    def submit(self, definition: Dict[str, Any], idempotency_key: Optional[str] = None
               ) -> Dict[str, Any]:
        """Submits a study definition (the document ``vbi-worker study`` takes) and returns its
        status, with its ``id``. With ``idempotency_key``, a retry of the same body queues
        nothing and answers the status of the study first submitted under that key."""
        headers = {"Idempotency-Key": idempotency_key} if idempotency_key else {}
        body = json.dumps(definition).encode("utf-8")
        return self._json("POST", "/v1/studies", body, headers)

    def status(self, study_id: str) -> Dict[str, Any]:
        """The study's status: ``state``, ``progress`` (runs done, percent, rate, ETA), times."""
        return self._json("GET", f"/v1/studies/{_quote(study_id)}")

    def wait(self, study_id: str, progress: Optional[Callable[[Dict[str, Any]], None]] = None,
             poll_seconds: float = 1.0, timeout: Optional[float] = None) -> Dict[str, Any]:
        """Polls the study every ``poll_seconds`` until it has finished and returns its last
        status (whatever the final state: check ``state``). ``progress`` is called with each
        status polled; after ``timeout`` seconds a :class:`TimeoutError` is raised."""
        started = time.monotonic()
        while True:
            status = self.status(study_id)
            if progress is not None:
                progress(status)
            if status["state"] in FINISHED:
                return status
            if timeout is not None and time.monotonic() - started > timeout:
                raise TimeoutError(
                    f"study {study_id} still {status['state']} after {timeout} s")
            time.sleep(poll_seconds)

    def results(self, study_id: str) -> Dict[str, Any]:
        """The results document (partial while the study runs: ``partial`` says so)."""
        return self._json("GET", f"/v1/studies/{_quote(study_id)}/results")

    def _export_path(self, study_id: str, format: str, inputs: str) -> str:
        if format not in EXPORT_FORMATS:
            raise ValueError(f"format must be one of {', '.join(EXPORT_FORMATS)}, got {format!r}")
        if inputs not in EXPORT_INPUTS:
            raise ValueError(f"inputs must be one of {', '.join(EXPORT_INPUTS)}, got {inputs!r}")
        return f"/v1/studies/{_quote(study_id)}/export?format={format}&inputs={inputs}"

    def export(self, study_id: str, format: str = "json", inputs: str = "all") -> IO[bytes]:
        """The study's SALib export as a binary stream to read (and close, or use in ``with``):
        ``json``, the ``SalibExport`` document, or ``csv``, one line per run, with ``inputs``
        ``all``, ``groups`` or ``none`` (see :data:`EXPORT_INPUTS`). It is streamed: the server
        sends a phase set at a time, compressed with gzip, which this undoes."""
        response = self._open("GET", self._export_path(study_id, format, inputs),
                              headers={"Accept-Encoding": "gzip"})
        if response.headers.get("Content-Encoding", "").lower() == "gzip":
            return _Closing(gzip.GzipFile(fileobj=response, mode="rb"), response)
        return response

    def export_size(self, study_id: str, format: str = "json", inputs: str = "all") -> int:
        """The export's size in bytes before compression, as the server estimates it from one
        phase set (``HEAD``, whose ``Vbi-Export-Size-Estimate`` says it), before downloading."""
        path = self._export_path(study_id, format, inputs)
        try:
            with self._open("HEAD", path) as response:
                return int(response.headers["Vbi-Export-Size-Estimate"])
        except VbiError:
            # A HEAD answer has no body: the refusal's problem comes with a GET's.
            with self._open("GET", path):
                raise VbiError(0, {}, f"the server refused HEAD {path} but not GET") from None

    def export_head(self, study_id: str, inputs: str = "all") -> Dict[str, Any]:
        """The export's head without its designs: SALib's ``problem`` dictionary,
        ``second_order``, the ``outputs`` and, unless ``inputs`` is ``all``, ``inputs`` and X's
        columns ``x_columns``. Only the first chunk of the streamed JSON export is read (the
        server stops when the connection closes)."""
        marker = b'"phase_sets":['
        head = b""
        with self.export(study_id, "json", inputs) as stream:
            while marker not in head:
                chunk = stream.read1(65536) if hasattr(stream, "read1") else stream.read(65536)
                if not chunk:
                    raise VbiError(0, {}, "the export ended before its phase sets")
                head += chunk
        document = json.loads(head[: head.index(marker) + len(marker)] + b"]}")
        document.pop("phase_sets")
        return document

    @staticmethod
    def indices_frame(results: Dict[str, Any]):
        """The Sobol' indices of a results document as a DataFrame, one row per output and
        group (see :func:`vbi_client.frames.indices_frame`)."""
        return frames.indices_frame(results)

    def export_frames(self, study_id: str, inputs: str = "all") -> frames.ExportFrames:
        """The study's SALib export as DataFrames: the problem from the JSON export's head,
        then the CSV export with ``inputs`` streamed into pandas and split per phase set (``x``
        has no columns with ``none``, one per group with ``groups``)."""
        head = self.export_head(study_id, inputs)
        columns = head.get("x_columns", head["problem"]["names"])
        with self.export(study_id, "csv", inputs) as stream:
            sets = frames.read_export_csv(stream, columns, head["outputs"])
        return frames.ExportFrames(head["problem"], bool(head["second_order"]),
                                   list(head["outputs"]), sets)


class _Closing:
    """A decompressing stream that also closes the response under it."""

    def __init__(self, stream: IO[bytes], response: IO[bytes]):
        self._stream = stream
        self._response = response

    def read(self, size: int = -1) -> bytes:
        return self._stream.read(size)

    def read1(self, size: int = -1) -> bytes:
        return self._stream.read1(size)

    def readable(self) -> bool:
        return True

    def __iter__(self):
        return iter(self._stream)

    def close(self) -> None:
        self._stream.close()
        self._response.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _quote(study_id: str) -> str:
    return urllib.parse.quote(str(study_id), safe="")
