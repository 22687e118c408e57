"""Shared fixtures: one trim and derivative source per test session (cheap, ~20 ms)."""

import functools
import os
import shutil
import tempfile

import pytest

from harness.threads import pin_blas_threads

from aircraft.condition import FlightCondition
from aircraft.damage import INTACT
from aircraft.extraction import extract
from aircraft.trim import trim_level_turn


pytest_plugins = ["pytester"]  # tests/test_pytest_plugin.py runs pytest on folders of scenario files

pin_blas_threads()  # as the CLI does: one BLAS thread per process (harness.threads)

# JSBSim variants are cached under $XDG_CACHE_HOME (aircraft.f16_variant): keep the tests (and the
# CLI subprocesses they start) out of the user's home, and leave nothing behind.
_VARIANT_CACHE = tempfile.mkdtemp(prefix="vvroll-test-cache-")
os.environ["XDG_CACHE_HOME"] = _VARIANT_CACHE


def pytest_unconfigure(config):
    shutil.rmtree(_VARIANT_CACHE, ignore_errors=True)


@pytest.fixture(scope="session")
def trim():
    return trim_level_turn(FlightCondition())


@pytest.fixture(scope="session")
def derivatives_for(trim):
    return functools.lru_cache(maxsize=None)(lambda state: extract(trim, state))


@pytest.fixture(scope="session")
def derivatives(derivatives_for):
    return derivatives_for(INTACT)


@pytest.fixture(scope="session")
def four(tmp_path_factory):
    """A four-run grid campaign (tests/campaign_common.FOUR) flown once on a LocalCluster of 2 workers, its
    histories kept: (campaign, its folder, run_campaign's result). Shared by test_campaign*.py; copy the
    folder before changing it."""
    from campaign_common import FOUR, write_toml
    from harness.campaign import spec as cspec
    from harness.campaign.runner import run_campaign
    tmp = tmp_path_factory.mktemp("four")
    c = cspec.load(write_toml(tmp, FOUR))
    out = tmp / "out"
    res = run_campaign(c, out, workers=2, keep_histories=True, progress=False)
    return c, out, res
