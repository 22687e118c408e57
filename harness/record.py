"""The in-memory run record: what a run produces, judged once and written once.

A :class:`RunRecord` holds the run's info (run.json's dict), its tables (history, modes, timing,
identification; columns in harness.schema) and, once judged (harness.judging), its verdicts. A
live run fills :class:`LiveTable` rows as the loop goes (columnar numpy, preallocated); a folder
read back (harness.reader) gives :class:`FrameTable` s holding what pandas read from the CSV files.

The live record holds what the files hold: the numeric columns written "%.9g" are rounded to 9
significant digits (:func:`round9`, exactly ``float(f"{v:.9g}")``) before they are written or
judged, and :meth:`LiveTable.frame` gives the DataFrame ``pandas.read_csv`` gives for the written
file (same values, same dtypes: a column of integers only is int64), so judging a live run and
judging its folder are one code path with the same numbers (tests/test_record.py). The timing
table is the exception: its ms values are judged at full precision live (the written file holds
4 decimals); they are machine-dependent and not part of any deterministic output anyway.
"""

from __future__ import annotations

import io
import math
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from aircraft import numba_cache as _numba_cache  # noqa: F401  (numba's cache folder set first)
from numba import njit

from harness import schema

# 10^0 .. 10^22: exactly representable doubles (5^22 < 2^53), so m / 10^k is one correct rounding
_P10 = np.array([float(10 ** k) for k in range(23)])


@njit(cache=True)
def _round9_kernel(x, out, unsure):
    """out = x rounded to 9 significant digits as float(f"{x:.9g}") gives it, for every x where this
    is certain; the indices where it is not (a 10th digit within 1e-6 of a tie, magnitudes beyond
    1e+-22) go to ``unsure`` (their count is returned) for the exact Python path."""
    n = 0
    for i in range(x.size):
        v = x[i]
        if v == 0.0 or not np.isfinite(v):
            out[i] = v
            continue
        a = abs(v)
        k = 8 - int(math.floor(math.log10(a)))
        y = 0.0
        ok = False
        for _ in range(3):  # log10 may be one decade off next to a power of ten
            if k > 22 or k < -22:
                break
            y = a * _P10[k] if k >= 0 else a / _P10[-k]  # one rounding: |error| <= 6e-8 for y < 1e9
            if y >= 1e9:
                k -= 1
            elif y < 1e8:
                k += 1
            else:
                ok = True
                break
        if not ok or abs(y - math.floor(y) - 0.5) < 1e-6:
            unsure[n] = i
            n += 1
            continue
        m = math.floor(y + 0.5)  # an integer < 2^53, exact
        r = m / _P10[k] if k >= 0 else m * _P10[-k]  # the correctly rounded decimal m * 10^-k
        out[i] = r if v > 0.0 else -r
    return n


def round9(values: np.ndarray) -> np.ndarray:
    """``values`` (float64, any shape) rounded to what "%.9g" writes: float(f"{v:.9g}") for each."""
    x = np.ascontiguousarray(values, dtype=float).reshape(-1)
    out = np.empty_like(x)
    unsure = np.empty(x.size, dtype=np.int64)
    n = _round9_kernel(x, out, unsure)
    for i in unsure[:n]:
        out[i] = float(f"{x[i]:.9g}")
    return out.reshape(np.shape(values))


def _csv_text(value: str) -> str:
    """A text field as csv.writer (QUOTE_MINIMAL) writes it."""
    if any(ch in value for ch in ',"\r\n'):
        return '"' + value.replace('"', '""') + '"'
    return value


class LiveTable:
    """Rows of one schema table as a run appends them: numeric columns in a float64 array, text
    columns in lists. ``append(numbers, texts)``: the numeric values in schema order (text columns
    left out), then the text values in schema order.

    A signal (KeyboardInterrupt) may land between any two bytecodes of a run (harness.interrupt), so
    every change of the rows counted is one store, done last (its commit): ``_rows`` is the pair
    (rows in ``num`` and the text lists, rows appended by :meth:`append_own` not yet converted); a
    row appended is counted only once it is whole, and rows converted move from the second to the
    first in one assignment. Interrupted anywhere, the table holds the rows committed before, each
    once (tests/test_faults_write_path.py delivers a signal at every bytecode of this class)."""

    def __init__(self, table: schema.Table, capacity: int = 64):
        self.schema = table
        self.names = table.names
        self.text_at = [i for i, c in enumerate(table.columns) if c.fmt == "text"]
        self.num_at = [i for i, c in enumerate(table.columns) if c.fmt != "text"]
        self.num_fmt = [table.columns[i].fmt for i in self.num_at]
        self._nines = np.array([f == "%.9g" for f in self.num_fmt])
        self.num = np.empty((max(int(capacity), 1), len(self.num_at)))
        self.text: list[list[str]] = [[] for _ in self.text_at]  # may run past the rows counted: cut on use
        self._rows: tuple[int, list] = (0, [])  # (rows converted, [(numbers, texts) appended by append_own])
        self.rounded = 0  # rows [0, rounded) hold the written values (round9)
        fields = [""] * len(table.columns)
        for j, i in enumerate(self.num_at):
            fields[i] = self.num_fmt[j]
        for i in self.text_at:
            fields[i] = "%s"
        self._line = ",".join(fields) + "\n"

    @property
    def n(self) -> int:
        """Rows appended, the pending ones included."""
        done, pending = self._rows
        return done + len(pending)

    def __len__(self) -> int:
        return self.n

    def _grow(self, rows: int) -> None:
        if rows > len(self.num):
            self.num = np.concatenate([self.num, np.empty((max(rows, 2 * len(self.num)) - len(self.num),
                                                           self.num.shape[1]))])

    def _texts(self, done: int, rows) -> None:
        """The text lists cut to ``done`` rows, then ``rows``' texts (lists of the texts of each row)."""
        for j, column in enumerate(self.text):
            del column[done:]
            column.extend(texts[j] for texts in rows)

    def append(self, numbers, texts=()) -> None:
        """One row: the numeric values converted to float64 now (numpy's conversion; a value it cannot
        convert raises here, in the step that made it, and the row is not added)."""
        self._settle()
        done = self._rows[0]
        self._grow(done + 1)
        self.num[done] = numbers
        self._texts(done, (texts,))
        self._rows = (done + 1, [])  # the commit

    def append_own(self, numbers, texts=()) -> None:
        """One row of numbers the harness computed itself (floats, ints, bools: the paper's law's step,
        the plant's state), kept as given and converted with the other pending rows at the next read
        (:meth:`_settle`): the same float64 values as :meth:`append`, one numpy conversion for all of
        them (a 58-column history row: ~5 us a row appended one at a time, ~1.5 us pending; timeit).
        The row counts from the one list.append (its commit)."""
        self._rows[1].append((numbers, texts))

    def _settle(self) -> None:
        """Move the pending rows into ``num``: one np.array of them when numpy reads them as numbers of
        the table's width; else row by row as :meth:`append` converts them (raising as it does, the
        table keeping the rows before the one it cannot convert)."""
        done, rows = self._rows
        if not rows:
            return
        stop = done + len(rows)
        self._grow(stop)
        try:
            block = np.array([numbers for numbers, _ in rows])
        except (TypeError, ValueError):
            block = None
        if block is not None and block.dtype.kind in "biuf" and block.shape == (len(rows), self.num.shape[1]):
            self.num[done:stop] = block
        else:
            for i, (numbers, _) in enumerate(rows):
                try:
                    self.num[done + i] = numbers
                except Exception:  # the table keeps the rows before it, as append leaves it
                    self._texts(done, [texts for _, texts in rows[:i]])
                    self._rows = (done + i, [])
                    raise
        self._texts(done, [texts for _, texts in rows])
        self._rows = (stop, [])  # the commit: a signal before it leaves the rows pending, converted again next time

    def keep(self, rows: int) -> None:
        """Only the first ``rows`` rows (a step a signal cut short: harness.run keeps its tables' steps
        equal). Committed in one store, the rounding mark lowered first."""
        done, pending = self._rows
        if rows >= done + len(pending):
            return
        if rows >= done:
            self._rows = (done, pending[:rows - done])
        else:
            self.rounded = min(self.rounded, rows)
            self._rows = (rows, [])

    def round(self) -> None:
        """Round the rows appended since the last call to what the file holds (round9; rounding a
        rounded value again gives it back, so a signal before the mark moves costs nothing)."""
        self._settle()
        done = self._rows[0]
        if self.rounded < done and self._nines.any():
            block = self.num[self.rounded:done]
            block[:, self._nines] = round9(block[:, self._nines])
        self.rounded = done

    def header(self) -> str:
        return ",".join(self.names) + "\n"

    def lines(self, start: int, stop: int) -> str:
        """Rows [start, stop) as CSV text (the bytes csv.writer wrote for the same values)."""
        self.round()
        if start >= stop:
            return ""
        rows = self.num[start:stop].tolist()
        if self.text_at:
            texts = [[_csv_text(v) for v in column[start:stop]] for column in self.text]
            for r, row in enumerate(rows):
                for j, i in enumerate(self.text_at):
                    row.insert(i, texts[j][r])
        return "".join(self._line % tuple(row) for row in rows)

    def column(self, name: str) -> np.ndarray:
        """One column's values so far (rounded as written), a view for numeric columns."""
        i = self.names.index(name)
        self._settle()
        if i in self.text_at:
            return np.array(self.text[self.text_at.index(i)][:self.n], dtype=object)
        self.round()
        return self.num[:self.n, self.num_at.index(i)]

    def frame(self) -> pd.DataFrame:
        """The DataFrame pandas.read_csv gives for the written file: same values and dtypes (a
        column written "%.9g" whose values all print as integers is int64; an empty table has
        object columns)."""
        self.round()
        if self.n == 0:
            return pd.DataFrame({name: pd.Series([], dtype=object) for name in self.names})
        data = {}
        num = self.num[:self.n]
        with np.errstate(invalid="ignore"):  # whole-block tests, per column: all finite, |v| < 1e9, integral
            integral = self._nines & np.isfinite(num).all(axis=0) & (np.abs(num) < 1e9).all(axis=0) \
                & (num == np.floor(num)).all(axis=0)
        for j, i in enumerate(self.num_at):
            col = num[:, j]
            data[self.names[i]] = col.astype(np.int64) if integral[j] else col.copy()
        for j, i in enumerate(self.text_at):
            texts = self.text[j][:self.n]
            data[self.names[i]] = pd.array(texts, dtype="str") if texts else []
        return pd.DataFrame({name: data[name] for name in self.names})


class TextTable:
    """Rows kept as the strings the file holds (a rare table: identification.csv); its frame is
    read from that text by pandas, as a folder's is."""

    def __init__(self, table: schema.Table):
        self.schema = table
        self.names = table.names
        self.rows: list[list[str]] = []

    def __len__(self) -> int:
        return len(self.rows)

    def append(self, row: list[str]) -> None:
        self.rows.append(row)  # one store: the commit

    def keep(self, rows: int) -> None:
        del self.rows[rows:]

    def header(self) -> str:
        return ",".join(self.names) + "\n"

    def lines(self, start: int, stop: int) -> str:
        return "".join(",".join(_csv_text(v) for v in row) + "\n" for row in self.rows[start:stop])

    def frame(self) -> pd.DataFrame:
        return pd.read_csv(io.StringIO(self.header() + self.lines(0, len(self.rows))))


class FrameTable:
    """A table read back from a run folder (harness.reader): what pandas read."""

    def __init__(self, df: pd.DataFrame):
        self.df = df

    def __len__(self) -> int:
        return len(self.df)

    def column(self, name: str) -> np.ndarray:
        return self.df[name].values

    def frame(self) -> pd.DataFrame:
        return self.df


@dataclass
class RunRecord:
    """One run. ``info``: run.json's content (scenario as flown, plant, trim, settings, versions,
    status, message, ...), as the JSON file holds it. ``timing``/``identification`` may be None (a
    folder without them, a run without an estimator). ``claims``/``criteria``/``summary``: the
    verdicts and summary once judged (harness.judging) or as metrics.json holds them;
    ``controller_ms``: the controller's timing summary (timing.json)."""

    info: dict
    history: LiveTable | FrameTable
    modes: LiveTable | FrameTable
    timing: LiveTable | FrameTable | None = None
    identification: TextTable | FrameTable | None = None
    claims: list = field(default_factory=list)
    criteria: list = field(default_factory=list)
    summary: dict = field(default_factory=dict)
    controller_ms: dict = field(default_factory=dict)  # timing summary (timing.json; not deterministic)

    @property
    def status(self) -> str:
        return self.info.get("status", "unknown")

    @property
    def message(self) -> str:
        return self.info.get("message", "")

    @property
    def scenario(self) -> dict:
        return self.info.get("scenario") or {}

    @property
    def plant(self) -> str:
        return self.info.get("plant", "")

    @property
    def label(self) -> str:
        return self.info.get("label") or self.scenario.get("name", "")

    def keep_steps(self, dt_s: float) -> None:
        """After a run that ended early (a signal, a crash), the rows of the steps whose history row was
        appended, in every table: a step appends its modes, identification and timing rows first and its
        history row last (harness.run), so a step cut short leaves at most one row too many in each."""
        steps = len(self.history)
        for table in (self.timing, self.identification):
            if table is not None:
                table.keep(steps)
        t_last_s = (steps - 1) * dt_s + 0.5 * dt_s
        modes_t_s = self.modes.column("t_s")
        self.modes.keep(int(np.count_nonzero(modes_t_s <= t_last_s)))

    def tables(self) -> dict[str, LiveTable | TextTable | FrameTable]:
        return {name: t for name, t in (("history", self.history), ("modes", self.modes), ("timing", self.timing),
                                        ("identification", self.identification)) if t is not None}


def live_record(info: dict, n_steps: int, modes_every_steps: int, identified: bool) -> RunRecord:
    """An empty record for a run of ``n_steps`` controller steps."""
    return RunRecord(info=info, history=LiveTable(schema.HISTORY, n_steps),
                     modes=LiveTable(schema.MODES, n_steps // max(modes_every_steps, 1) + 1),
                     timing=LiveTable(schema.TIMING, n_steps),
                     identification=TextTable(schema.IDENTIFICATION) if identified else None)
