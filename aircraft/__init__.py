"""vvroll's plant models, trim, derivatives and damage. Importing it sets numba's cache folder for
this source state first (aircraft.numba_cache), before any kernel is compiled."""

from aircraft import numba_cache as _numba_cache

_numba_cache.configure()
