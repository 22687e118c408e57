"""vvroll's control law: linearization, LQ, LP limiter, identification. Imports aircraft.numba_cache
first: numba's cache folder for this source state is set before any kernel is compiled."""

from aircraft import numba_cache as _numba_cache  # noqa: F401
