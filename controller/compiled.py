"""Calling numba-compiled kernels from the control loop."""

from __future__ import annotations


def interruptible(kernel):
    """``kernel`` (a numba dispatcher) called so that a signal handler's exception stays itself: a
    KeyboardInterrupt raised by a handler while the dispatcher boxes its result comes out of numba as
    "SystemError: ... returned a result with an exception set" (seen: SIGINT mid-run recorded as a
    crash); it is re-raised as the KeyboardInterrupt it was."""
    def call(*args):
        try:
            return kernel(*args)
        except SystemError as exc:
            cause, seen = exc, 0
            while isinstance(cause, SystemError) and seen < 8:  # numba may nest them
                cause, seen = cause.__cause__ or cause.__context__, seen + 1
            if isinstance(cause, KeyboardInterrupt):
                raise cause from None
            raise
    call.__doc__ = kernel.__doc__
    call.__name__ = kernel.__name__
    call.kernel = kernel
    return call

