"""What a process builds once and reuses across the runs it flies (campaign workers, validate's
workers, a notebook): the LP limiter's CVXPY problems with their canonical data, per limiter
settings and horizon, and the derivative sets, per (condition, aircraft configuration, damage),
as trim already is (aircraft.trim.cached_trim).

Neither holds state from one run to the next: the limiter's solves are stateless (DAQP on the
canonical data, Clarabel/HiGHS through CVXPY without warm starts; its diagnostic counters are
zeroed when it is handed out again) and a derivative set is a frozen dataclass, so a run flies the
same numbers whatever its process flew before (tests/test_record.py: same rows with and without
reuse, same bytes as a fresh process).
"""

from __future__ import annotations

import functools
import threading

from aircraft.config import AircraftConfig
from aircraft.condition import FlightCondition
from aircraft.damage import Damage
from aircraft.derivatives import DerivativeSet
from aircraft.extraction import extract
from aircraft.trim import derivative_trim
from controller.limiter import CommandLimiter
from controller.settings import LimiterSettings

ENABLED = True  # False: build everything anew for every run (the reference the tests compare with)


@functools.lru_cache(maxsize=8)
def _limiter(settings: LimiterSettings, horizon_steps: int, thread: int) -> CommandLimiter:
    return CommandLimiter(settings, horizon_steps)


def limiter(settings: LimiterSettings, horizon_steps: int) -> CommandLimiter | None:
    """This thread's CommandLimiter for these settings (None when reuse is off: the law builds one):
    one per thread, since a solve fills the limiter's buffers (runs flown in threads at once each
    have their own); a thread flies its runs one after another."""
    if not ENABLED:
        return None
    lim = _limiter(settings, horizon_steps, threading.get_ident())
    lim.fallbacks = lim.direct_fallbacks = 0
    for direct in lim.direct_problems:
        direct.presolve_misses = 0
    return lim


@functools.lru_cache(maxsize=512)
def _derivatives(condition: FlightCondition, config: AircraftConfig, state: Damage) -> DerivativeSet:
    return extract(derivative_trim(condition, config), state)


def derivatives_source(condition: FlightCondition, config: AircraftConfig):
    """damage -> DerivativeSet at the derivative trim of (condition, config) ([plant] trim), extracted
    once per process and damage (once per run when reuse is off)."""
    if ENABLED:
        return functools.partial(_derivatives, condition, config)
    d_trim = derivative_trim(condition, config)
    return functools.lru_cache(maxsize=None)(lambda state: extract(d_trim, state))
