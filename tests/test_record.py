"""The run record (harness.record), its schema (harness.schema), writers and reader: the written bytes
are those of the positional csv.writer rows they replaced, the live record holds what the files
hold, and judging a live run and judging its folder give the same verdicts and values."""

from __future__ import annotations

import csv
import dataclasses
import io
import json
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from harness import judging, reader, schema
from harness import scenario as scen
from harness.record import LiveTable, TextTable, round9
from harness.run import _fmt, fly_record, run_scenario

REPO = Path(__file__).resolve().parents[1]


def _reference(x: np.ndarray) -> np.ndarray:
    return np.array([float(f"{v:.9g}") for v in x])


def test_the_read_back_info_is_what_run_json_gives_back():
    """writers.as_read_back (json's C encoder, no indent) == json.loads(info_json(...)): the same
    dict, keys in the same order, on the values a run.json holds (numpy scalars, NaN, infinities,
    tuples, nested dicts, unsorted and non-string keys)."""
    from harness import writers
    info = {"z": 1, "a": {"y": np.float64(0.1), "b": (1, 2.5, "x"), "n": float("nan")}, "nums": [np.int64(3)],
            "m": {"q": np.bool_(True), "inf": -math.inf},
            "i": {2: "two", 1: None}, "f": {1.5: 1, 0.5: [()]}, "s": "ä\n\"", "t": 1e-300}
    slow, fast = json.loads(writers.info_json(info)), writers.as_read_back(info)
    assert json.dumps(fast) == json.dumps(slow)  # NaN != NaN: compare their texts, which keep the order
    assert list(fast) == list(slow) == sorted(info)
    assert fast["a"]["y"] == 0.1 and type(fast["nums"][0]) is float and fast["m"]["q"] == 1.0


def test_run_json_holds_the_scenario_and_its_digest_from_one_asdict():
    """The set-up builds asdict(scenario) once for run.json's scenario and its digest: the digest is
    scenario_digest's own and the scenario keeps the controller keys the digest leaves out."""
    from harness.run_identity import scenario_digest
    for name in ("vv-roll-rudder-failure", "alpha-pulse"):
        s = dataclasses.replace(scen.resolve(name), duration_s=0.05)
        info = fly_record(s, "truth", versions_info={}).info
        assert info["scenario_sha256"] == scenario_digest(s)
        assert info["scenario"]["controller"] == json.loads(json.dumps(dataclasses.asdict(s.controller)))
        assert info["scenario"]["controller"]["law"] == "rh-lq"


def test_the_timing_summary_is_pandas_median_quantile_and_max():
    from harness.metrics import timing_summary
    rng = np.random.default_rng(7)
    for n in (1, 2, 3, 5, 20, 21, 100, 500, 501, 1000):
        for column in (rng.lognormal(-1.0, 0.8, n), np.round(rng.lognormal(-1.0, 0.8, n), 4),
                       np.where(rng.random(n) < 0.3, np.nan, rng.random(n)), np.full(n, 0.25),
                       rng.lognormal(-1.0, 0.8, n) * 10.0 ** rng.integers(-3, 4, n)):
            s = pd.Series(column)
            want = {"median": float(s.median()), "p95": float(s.quantile(0.95)), "max": float(s.max())}
            got = timing_summary(column)
            assert json.dumps(got) == json.dumps(want), (n, got, want)  # NaN-aware, exact
    assert all(math.isnan(v) for v in timing_summary(np.full(3, np.nan)).values())
    assert timing_summary(pd.Series([1, 3, 2]).values) == {"median": 2.0, "p95": 2.9, "max": 3.0}


def test_round9_is_what_the_9_digit_text_reads_back_as():
    rng = np.random.default_rng(7)
    x = rng.standard_normal(200_000) * 10.0 ** rng.uniform(-25, 25, 200_000)
    x[:2000] = [float(f"{v:.10g}") for v in x[:2000]]  # a 10th digit: ties and near-ties
    x[2000:2100] = [float(f"{v:.9g}5") if "e" not in f"{v:.9g}" and "." in f"{v:.9g}" else v for v in x[2000:2100]]
    powers = 10.0 ** np.arange(-24, 25)
    x[3000:3000 + 4 * powers.size] = np.concatenate([powers, -powers, powers * (1 - 1e-16), powers * 0.99999999995])
    x[4000:4012] = [np.nan, np.inf, -np.inf, 0.0, -0.0, 5e-324, 1.7e308, 999999999.5, 99999999.95, 0.5, 1e22, 1e23]
    got, ref = round9(x), _reference(x)
    same = (got == ref) | (np.isnan(got) & np.isnan(ref))
    assert same.all(), (x[~same][:5], got[~same][:5], ref[~same][:5])
    assert (np.signbit(got) == np.signbit(ref)).all()
    assert round9(x.reshape(1000, 200)).shape == (1000, 200)


def _old_rows(table: schema.Table, rows: list[list]) -> str:
    """What the run loop wrote before the record: csv.writer rows of _fmt values."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(table.names)
    for r in rows:
        w.writerow([_fmt(v) for v in r])
    return buf.getvalue()


def _random_history_rows(n: int, seed: int = 3) -> list[list]:
    rng = np.random.default_rng(seed)
    rows = []
    for k in range(n):
        row = []
        for c in schema.HISTORY.columns:
            if c.fmt == "text":
                row.append(["inactive", "optimal", "least_violation", "disabled"][k % 4])
            elif c.unit in ("flag",):
                row.append(bool(rng.integers(2)))
            elif c.unit == "count":
                row.append(int(rng.integers(0, 50)))
            else:
                row.append(float(rng.standard_normal() * 10.0 ** rng.integers(-12, 10)))
        rows.append(row)
    rows[0][1], rows[1][1], rows[2][1] = float("nan"), float("inf"), -0.0
    return rows


def _live(table: schema.Table, rows: list[list]) -> LiveTable:
    live = LiveTable(table, capacity=2)  # grows as rows come
    for r in rows:
        live.append([v for v, c in zip(r, table.columns) if c.fmt != "text"],
                    [v for v, c in zip(r, table.columns) if c.fmt == "text"])
    return live


def test_rows_appended_own_are_the_rows_appended_one_by_one():
    """LiveTable.append_own (the paper's law's rows, converted together at the next read) gives the
    values, text, rounding and frame that append gives, read mid-run and at the end, mixed with append;
    a value numpy cannot convert raises at the read and the table keeps the rows before it, as append
    leaves it."""
    rows = _random_history_rows(300)
    rows[5][schema.HISTORY.names.index("t_s")] = np.float64(0.05)  # numpy scalars too
    split = [([v for v, c in zip(r, schema.HISTORY.columns) if c.fmt != "text"],
              [v for v, c in zip(r, schema.HISTORY.columns) if c.fmt == "text"]) for r in rows]
    one, own = LiveTable(schema.HISTORY, capacity=2), LiveTable(schema.HISTORY, capacity=2)
    for k, (numbers, texts) in enumerate(split):
        one.append(numbers, texts)
        (own.append if k % 7 == 3 else own.append_own)(tuple(numbers), texts)
        if k in (0, 99, 150):
            assert len(own) == len(one) and own.lines(0, len(own)) == one.lines(0, len(one))
            np.testing.assert_array_equal(own.column("p_stab_rad_s"), one.column("p_stab_rad_s"))
    assert own.header() + own.lines(0, len(own)) == one.header() + one.lines(0, len(one)) == \
        _old_rows(schema.HISTORY, rows)
    pd.testing.assert_frame_equal(own.frame(), one.frame(), check_exact=True)
    bad = LiveTable(schema.HISTORY)
    for k, (numbers, texts) in enumerate(split[:6]):
        bad.append_own(tuple("x" if k == 4 and j == 3 else None if k == 2 and j == 3 else v
                             for j, v in enumerate(numbers)), texts)
    assert len(bad) == 6
    with pytest.raises(ValueError, match="could not convert string to float: 'x'"):
        bad.frame()
    assert len(bad) == 4 and bad.lines(0, 2) == one.lines(0, 2) and bad.lines(3, 4) == one.lines(3, 4)
    assert math.isnan(bad.num[2, 3])  # None: NaN, as append converts it
    assert list(bad.column("lp_status")) == [r[1][0] for r in split[:4]]
    # a signal while the pending rows are converted leaves them pending: nothing lost
    import harness.record as record_module
    again = LiveTable(schema.HISTORY)
    for numbers, texts in split[:5]:
        again.append_own(tuple(numbers), texts)
    real_array = record_module.np.array

    def interrupted(*args, **kwargs):
        record_module.np.array = real_array
        raise KeyboardInterrupt
    record_module.np.array = interrupted
    try:
        with pytest.raises(KeyboardInterrupt):
            again.lines(0, 5)
    finally:
        record_module.np.array = real_array
    assert len(again) == 5 and again.lines(0, 5) == one.lines(0, 5)
    wide = LiveTable(schema.TIMING)
    wide.append_own((1.0,) * (len(schema.TIMING.columns) + 1))
    with pytest.raises(ValueError):
        wide.column("t_s")
    assert len(wide) == 0


def test_the_written_bytes_are_those_of_the_positional_rows():
    rows = _random_history_rows(300)
    live = _live(schema.HISTORY, rows)
    text = live.header() + live.lines(0, 120) + live.lines(120, 300)  # in blocks, as the run flushes
    assert text == _old_rows(schema.HISTORY, rows)


def test_a_text_field_is_quoted_as_csv_writer_quotes_it():
    table = schema.Table("t", "t.csv", "", (schema.Column("a", "-", "", ""), schema.Column("b", "-", "", "", "text")))
    rows = [[1.5, 'say "no", twice'], [2.0, "plain"], [3.0, ""]]
    live = _live(table, rows)
    assert live.header() + live.lines(0, 3) == _old_rows(table, rows)
    assert list(live.column("b")) == ['say "no", twice', "plain", ""]


def test_the_live_frame_is_what_pandas_reads_from_the_file():
    rows = _random_history_rows(200)
    for r in rows:
        r[schema.HISTORY.names.index("t_s")] = 0.01 * rows.index(r)
    for r in rows:  # a float column that happens to hold integers only is read as int64
        r[schema.HISTORY.names.index("eps_p")] = 0.0
    live = _live(schema.HISTORY, rows)
    read = pd.read_csv(io.StringIO(live.header() + live.lines(0, len(rows))))
    assert read.eps_p.dtype == np.int64 and read.failure_active.dtype == np.int64
    pd.testing.assert_frame_equal(live.frame(), read, check_exact=True)
    empty = LiveTable(schema.MODES)
    pd.testing.assert_frame_equal(empty.frame(), pd.read_csv(io.StringIO(empty.header())), check_exact=True)


def test_a_text_table_reads_as_its_file():
    t = TextTable(schema.IDENTIFICATION)
    t.append(["0", "", ""] + ["0"] * 4 + ["1.5"] * (len(schema.IDENTIFICATION.columns) - 7))
    pd.testing.assert_frame_equal(t.frame(), pd.read_csv(io.StringIO(t.header() + t.lines(0, 1))))


def test_the_data_dictionary_is_the_schema():
    path = REPO / "docs" / "data-dictionary.md"
    assert path.read_text(encoding="utf-8") == schema.data_dictionary(), \
        "docs/data-dictionary.md is stale: python -m harness.schema > docs/data-dictionary.md"


def test_the_campaign_row_columns_are_the_stores():
    from harness.campaign import store
    names = [n for n, _ in store.BASE_FIELDS] + ["param.<path>"] + [n for n, _ in store.RESULT_FIELDS]
    assert schema.CAMPAIGN_ROWS.names == names


def test_every_table_column_has_a_unit_and_a_meaning():
    for table in schema.RUN_TABLES + (schema.CAMPAIGN_ROWS,):
        assert len(set(table.names)) == len(table.names), table.file
        for c in table.columns:
            assert c.unit and c.meaning and c.fmt in ("%.9g", "%.4f", "text", "int"), (table.file, c)
            assert c.meaning != schema.UNDOCUMENTED, f"{table.file}: column {c.name} has no meaning in harness.schema"
    assert schema.HISTORY.column("eps_alpha").unit == "rad" and "CUMULATIVE" in \
        schema.HISTORY.column("surfaces_saturated").meaning


def _without_timing(results):
    out = []
    for c in results:
        d = c if isinstance(c, dict) else dataclasses.asdict(c)
        if d["claim_id"] == "real_time_margin":  # machine-dependent: its value is the live timing's
            d = {**d, "value": None, "note": None, "passed": None, "verdict": None}
        out.append(d)
    return json.dumps(out, sort_keys=True)  # NaN as NaN: equal to itself


@pytest.mark.parametrize("name", ["vv-roll-rudder-failure", "alpha-pulse-elevator-failure-identified"])
def test_judging_a_live_run_and_its_folder_is_one_path(name, tmp_path):
    s = dataclasses.replace(scen.resolve(name), duration_s=1.5)
    result = run_scenario(s, "truth", tmp_path)
    live = fly_record(s, "truth")
    folder = reader.read_record(tmp_path, verdicts=False)
    for table in ("history", "modes", "identification"):
        a, b = getattr(live, table), getattr(folder, table)
        if a is None:
            assert b is None
            continue
        pd.testing.assert_frame_equal(a.frame(), b.frame(), check_exact=True)
    judging.judge(folder)
    written = json.loads((tmp_path / "metrics.json").read_text())
    for results in (live.claims + live.criteria, folder.claims + folder.criteria):
        assert _without_timing(results) == _without_timing(written["claims"] + written["criteria"])
    assert _without_timing(list(result.claims) + list(result.criteria)) == _without_timing(live.claims + live.criteria)
    assert json.dumps(folder.summary, sort_keys=True) == json.dumps(written["summary"], sort_keys=True)
    # the live run is another flight: its real-time margin's verdict (in the counts) depends on the load
    def untimed(summary):
        return json.dumps({k: v for k, v in summary.items() if k != "verdicts"}, sort_keys=True)
    assert untimed(live.summary) == untimed(folder.summary)
    assert live.status == result.status == "completed"
    assert any(math.isfinite(c.value) for c in live.claims + live.criteria)


def test_reuse_across_runs_flies_the_same_numbers(monkeypatch):
    """The limiter and the derivative sets a process keeps (harness.reuse) change no number: a run
    flown after others in the same process equals the run flown with everything built anew."""
    from harness import reuse
    roll = dataclasses.replace(scen.resolve("vv-roll-rudder-failure"), duration_s=1.5)
    pulse = dataclasses.replace(scen.resolve("alpha-pulse"), duration_s=0.8)
    fly_record(roll, "truth")
    fly_record(pulse, "truth")
    again = fly_record(roll, "truth")  # limiter and both derivative sets from the cache
    assert reuse._limiter.cache_info().hits >= 2 and reuse._derivatives.cache_info().hits >= 2
    monkeypatch.setattr(reuse, "ENABLED", False)
    fresh = fly_record(roll, "truth")
    for table in ("history", "modes"):
        pd.testing.assert_frame_equal(getattr(again, table).frame(), getattr(fresh, table).frame(), check_exact=True)
    assert _without_timing(again.claims + again.criteria) == _without_timing(fresh.claims + fresh.criteria)
