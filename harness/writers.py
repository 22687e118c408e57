"""Serializing a run record (harness.record) once: CSV tables and JSON files of a run folder.

:class:`FolderWriter` streams the record's tables as the run goes: it writes the rows appended since
its last call and flushes them, every simulated second (harness.run), so a crash or Ctrl-C keeps
what was computed and no file ends in half a row; the bytes are those the positional csv.writer
rows wrote before the record existed (tests/test_record.py against a kept baseline). Files are
created without following links (harness.rundir.open_stream); JSON files are written whole and
renamed (harness.rundir.write_atomic, write_status).
"""

from __future__ import annotations

import json
from dataclasses import asdict
from pathlib import Path

from harness import rundir
from harness.record import RunRecord


def info_json(info: dict) -> str:
    """run.json's text for ``info``."""
    return json.dumps(info, indent=2, sort_keys=True, default=float)


def as_read_back(info: dict) -> dict:
    """The dict run.json's text gives back, ``json.loads(info_json(info))``, without the indented
    text: the same encoding without ``indent`` (json's C encoder; ``indent`` selects its pure-Python
    one, ~4 ms per run.json), which reads back as the same dict (same keys in the same sorted order,
    the same float reprs, NaN, ``default=float`` for numpy scalars; tests/test_record.py)."""
    return json.loads(json.dumps(info, sort_keys=True, default=float))


def metrics_json(record: RunRecord) -> str:
    """metrics.json's text: status, label, the claims, the general criteria and the summary with the
    verdict counts (harness.judging fills them)."""
    return json.dumps({"status": record.status, "message": record.message, "label": record.info["label"],
                       "claims": [asdict(c) for c in record.claims], "criteria": [asdict(c) for c in record.criteria],
                       "summary": record.summary}, indent=2, sort_keys=True)


def timing_json(controller_ms: dict, wall_s: float) -> str:
    return json.dumps({"controller_ms": controller_ms, "wall_s": wall_s}, indent=2, sort_keys=True)


class FolderWriter:
    """The record's tables streamed into ``out`` (history.csv, timing.csv, modes.csv, and
    identification.csv when the record has that table). Raises rundir.OutputError if a file cannot
    be created, OSError if it cannot be written."""

    def __init__(self, out: Path, record: RunRecord):
        self.record = record
        self.files = {}
        self.done = {}
        try:
            for name, table in record.tables().items():
                fh = rundir.open_stream(Path(out) / table.schema.file)
                self.files[name] = fh
                self.done[name] = 0
                fh.write(table.header())
        except BaseException:
            self.close()
            raise

    def write(self) -> None:
        """Write and flush every row appended since the last call."""
        for name, fh in self.files.items():
            table = self.record.tables()[name]
            n = len(table)
            if n > self.done[name]:
                fh.write(table.lines(self.done[name], n))
                self.done[name] = n
            fh.flush()

    def close(self) -> None:
        """Close every file (the first error, e.g. a full disk on the last flush, is raised after
        all are closed)."""
        error = None
        for fh in self.files.values():
            try:
                fh.close()
            except OSError as exc:
                error = error or exc
        self.files = {}
        if error is not None:
            raise error


def write_status(out: Path, info: dict) -> None:
    rundir.write_status(Path(out) / "run.json", info_json(info))
