"""A campaign's local Dask cluster keeps its chatter to itself: no INFO record of distributed's
scheduler, nanny or worker reaches the root logger (pytest's "Captured log call" of a failed campaign
test, a notebook's logging), and the "distributed" logger's level is given back afterwards.

Before: LocalCluster(silence_logs=CRITICAL) quiets distributed's own stream handlers only, so a
failed `test_*.toml` campaign item printed ~27 lines ("Register worker addr", "Nanny asking worker to
close", "Lost all workers", ...) under its failure text."""

from __future__ import annotations

import logging

import distributed  # noqa: F401  (its logging config applied, as a campaign finds it)

from harness.campaign.engine import Engine


def test_local_engine_logs_nothing_below_critical_and_restores_the_level(caplog):
    log = logging.getLogger("distributed")
    before = log.level
    caplog.set_level(logging.DEBUG)
    log.setLevel(before)                       # caplog.set_level touches the root only
    with Engine(workers=1) as engine:
        assert engine.slots() == 1
    chatter = [r for r in caplog.records if r.name.startswith("distributed") and r.levelno < logging.CRITICAL]
    assert not chatter, [f"{r.name}: {r.getMessage()}" for r in chatter[:5]]
    assert log.level == before
