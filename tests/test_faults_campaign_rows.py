"""Fault injection, signals: a signal at any bytecode of the campaign table's writing
(harness.campaign.store.RowStore: a row's append, its part, the merges every COMPACT_PARTS parts, the
final merge into rows.parquet) loses no row the campaign received and leaves none twice
(tests/faults_inject.py delivers it, deterministically, at each place).

The store's parts are idempotent (a part written again holds the same rows; readers keep one row per
digest), so a signal inside a flush or a merge costs nothing. The loss was a signal while a received
row was being turned into the table's columns (RowStore._flat), before it reached the buffer: that row
was dropped (the campaign then interrupted; --resume flew it again). A signal at the call itself (append's
first statement, before its ``try``) is the caller's: the row counts as not received (the same as one a
moment earlier, while the engine hands it over), and --resume flies it again.
"""

import contextlib
import dis

import pytest

import faults_inject as fi
from campaign_common import write_toml
from harness import interrupt, rundir
from harness.campaign import spec as cspec
from harness.campaign import store
from harness.campaign.task import row_record

NINE = """
name = "nine"
base = "alpha-pulse"
plants = ["truth"]
[grid]
"condition.mach" = [0.6, 0.65, 0.7]
"controller.weights.q_alpha" = [10.0, 15.0, 20.0]
"""
FILES = {store.__file__, rundir.__file__, interrupt.__file__, contextlib.__file__}


@pytest.fixture(scope="module")
def campaign(tmp_path_factory):
    root = tmp_path_factory.mktemp("rows")
    c = cspec.load(write_toml(root, NINE))
    schema = store.schema(store.param_types(c.grid, []))
    rows = [row_record(case, "completed", "", [], {"least_damping": 0.1, "max_real_s_1_s": 0.0, "peak_rate_rad_s": 0.0,
                                                  "t_end_s": 0.6, "lp_active_steps": 0}, 1.0, 1.0, "w")
            for case in c.cases()]
    return root, c.name, schema, rows


def _write(out, name, schema, rows, tracer):
    """The runner's way: each row appended as it arrives, the table merged at the end (in its finally,
    held back from signals). Returns (rows whose append was called, raised)."""
    table = store.RowStore(out, schema, name)
    called, raised = 0, None
    tracer.armed = True
    try:
        with tracer:
            for row in rows:
                called += 1
                table.append(row)
    except KeyboardInterrupt as exc:
        raised = exc
    finally:
        with interrupt.deferred():
            table.consolidate()
    return called, raised


def test_a_signal_anywhere_in_the_campaign_tables_writing_keeps_every_received_row_once(campaign, monkeypatch):
    root, name, schema, rows = campaign
    monkeypatch.setattr(store, "COMPACT_PARTS", 3)
    with fi.handlers():
        tracer = fi.Tracer(files=FILES)
        assert _write(root / "record", name, schema, rows, tracer) == (len(rows), None)
    body = next(i.offset for i in dis.get_instructions(store.RowStore.append) if i.argval == "interrupt")  # the try's
    places = {k: i for k, i in fi.first_places(tracer.keys).items() if not (k[1] == "append" and k[2] < body)}
    assert len(places) > 300
    bad = []
    with fi.handlers():
        for key in places:
            out = root / f"at-{len(bad)}-{places[key]}"
            tracer = fi.Tracer(at=key, files=FILES)
            called, raised = _write(out, name, schema, rows, tracer)
            if tracer.delivered_at != key:
                bad.append(f"{key}: not reached")
                continue
            on_disk = store.read_table(out, schema, name)
            ids = on_disk.column("row_id").to_pylist()
            digests = [r["digest"] for r in rows[:called]]
            leftovers = store.part_files(out)
            if not isinstance(raised, KeyboardInterrupt) or on_disk.column("digest").to_pylist() != digests \
                    or ids != sorted(ids) or leftovers:
                bad.append(f"{key}: {called} rows received, {len(ids)} kept {ids}, parts left {len(leftovers)}, "
                           f"raised {raised!r}")
    assert not bad, f"{len(bad)} of {len(places)} places:\n" + "\n".join(bad[:20])
