"""The campaign engine: dask.distributed, on a LocalCluster it starts or on an existing cluster.

Local: one worker process per core (or ``workers``), one thread each, BLAS pinned to one thread
in every worker (environment at start-up and a WorkerPlugin; harness.threads). Remote:
``--scheduler tcp://HOST:8786`` submits to a cluster started with the stock commands::

    dask scheduler --host 127.0.0.1 --port 8786
    OPENBLAS_NUM_THREADS=1 PYTHONPATH=/path/to/vvroll dask worker tcp://127.0.0.1:8786 --nworkers 2 --nthreads 1

(workers on other machines run the same worker command with the scheduler's address, and need
vvroll importable.) A worker process that dies under a run (JSBSim aborts from C++, a worker is
killed) costs that run only: the scheduler is told not to retry a task whose worker died
(``allowed_failures = 0``) and the engine keeps no more tasks in flight than there are worker
threads, so only the running task is lost; it comes back as an ``error`` row with the reason.
"""

from __future__ import annotations

import contextlib
import logging
import os
from concurrent.futures import CancelledError
from typing import Callable, Iterable

from harness.campaign.cases import Case
from harness.campaign.task import fly_case, lost_row

WAIT_FOR_WORKERS_S = 60.0
_BLAS_ENV = {v: "1" for v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")}


class EngineError(RuntimeError):
    """The cluster cannot be reached or has no workers (a user-facing, one-line reason)."""


LOCAL_WORKERS_PER_CORE = 4  # a local cluster's processes per core at most (each ~0.3 GB; more only slow each run)


def max_local_workers() -> int:
    """The most worker processes a local cluster starts: LOCAL_WORKERS_PER_CORE per core, at least 8."""
    return max(8, LOCAL_WORKERS_PER_CORE * (os.cpu_count() or 1))


def check_local_workers(workers: int | None, flag: str = "--workers") -> None:
    """EngineError unless ``workers`` is None (one per core) or a whole number in 1..max_local_workers():
    `--workers 100000` would start that many processes, and the machine, not the campaign, runs out."""
    if workers is None:
        return
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise EngineError(f"{flag}: expected a positive number of worker processes, got {workers!r}")
    if workers > max_local_workers():
        raise EngineError(f"{flag}: {workers:,} local worker processes on {os.cpu_count() or 1} cores; at most "
                          f"{max_local_workers()} ({LOCAL_WORKERS_PER_CORE} per core, at least 8: more only slow "
                          "each run, at ~0.3 GB of memory each); for more, start a Dask cluster and give --scheduler")


def _pin_plugin():
    from distributed.diagnostics.plugin import WorkerPlugin

    class PinBlas(WorkerPlugin):
        name = "vvroll-pin-blas"

        def setup(self, worker):
            from harness.threads import pin_blas_threads
            pin_blas_threads()

    return PinBlas()


def _no_retries(dask_scheduler=None):
    dask_scheduler.allowed_failures = 0
    return dask_scheduler.allowed_failures


MAX_HANDSHAKE_BYTES = 1 << 20  # a Dask scheduler's first message (its handshake) is ~100 bytes


def scheduler_address(text: str) -> str:
    """``--scheduler`` checked before anything connects: ``tcp://HOST:PORT`` (or ``HOST:PORT``), HOST a
    name, an IPv4 address or a bracketed IPv6 address, PORT in 1..65535. Returns the tcp:// address;
    raises EngineError saying what is expected. Only tcp:// is accepted: tls:// needs a Dask
    security configuration vvroll does not pass, and inproc://, ucx:// or ws:// are not for a
    cluster of worker processes."""
    import ipaddress
    import re
    from urllib.parse import urlsplit
    expected = "expected tcp://HOST:PORT, e.g. tcp://127.0.0.1:8786"
    if not isinstance(text, str) or not text.strip():
        raise EngineError(f"--scheduler {text!r}: empty; {expected} (leave the flag out for a local cluster)")
    scheme = text.split("://", 1)[0].lower() if "://" in text else "tcp"
    if scheme != "tcp":
        raise EngineError(f"--scheduler {text}: the {scheme}:// transport is not supported; {expected}")
    try:
        parts = urlsplit(text if "://" in text else f"tcp://{text}")
        host, port = parts.hostname, parts.port
    except ValueError as exc:  # a bad IPv6 literal, a port out of range or not a number
        raise EngineError(f"--scheduler {text}: {exc}; {expected}") from None
    if parts.path not in ("", "/") or parts.query or parts.fragment or parts.username or parts.password:
        raise EngineError(f"--scheduler {text}: only a host and a port; {expected}")
    if not host:
        raise EngineError(f"--scheduler {text}: no host; {expected}")
    if port is None:
        raise EngineError(f"--scheduler {text}: no port (a Dask scheduler listens on 8786 by default); {expected}")
    if not 1 <= port <= 65535:
        raise EngineError(f"--scheduler {text}: port {port} is not in 1..65535; {expected}")
    try:
        ip = ipaddress.ip_address(host)
        return f"tcp://[{ip}]:{port}" if ip.version == 6 else f"tcp://{ip}:{port}"
    except ValueError:
        if len(host) > 253 or not all(re.fullmatch(r"[a-z0-9]([a-z0-9-]{0,61}[a-z0-9])?", label)
                                      for label in host.rstrip(".").split(".")):
            raise EngineError(f"--scheduler {text}: {host!r} is not a host name or IP address; {expected}") from None
        return f"tcp://{host}:{port}"


def _probe(address: str, timeout_s: float) -> None:
    """Connect to a tcp:// scheduler address and check, within ``timeout_s``, that what answers
    speaks first as a Dask scheduler does (a length-prefixed handshake naming its pickle protocol)
    before the Dask client sends a byte: a silent listener, an HTTP server or any other service is
    refused with EngineError instead of a hang or a huge allocation."""
    import socket
    import struct
    from urllib.parse import urlsplit
    parts = urlsplit(address)
    try:
        sock = socket.create_connection((parts.hostname, parts.port), timeout=timeout_s)
    except OSError as exc:
        raise EngineError(f"--scheduler {address}: cannot connect ({exc.strerror or exc})") from None
    try:
        sock.settimeout(timeout_s)
        head = b""
        try:
            while len(head) < 8:
                chunk = sock.recv(8 - len(head))
                if not chunk:
                    break
                head += chunk
        except socket.timeout:
            raise EngineError(f"--scheduler {address}: something listens there but sent no Dask handshake within "
                              f"{timeout_s:g} s; is it a Dask scheduler (`dask scheduler`)?") from None
        except OSError as exc:
            raise EngineError(f"--scheduler {address}: connection failed ({exc.strerror or exc})") from None
        if len(head) < 8:
            raise EngineError(f"--scheduler {address}: the connection was closed without a Dask handshake; is it a "
                              "Dask scheduler?")
        (n,) = struct.unpack("<Q", head)
        body = b""
        if 0 < n <= MAX_HANDSHAKE_BYTES:
            try:
                while len(body) < n:
                    chunk = sock.recv(n - len(body))
                    if not chunk:
                        break
                    body += chunk
            except OSError:
                pass
        if not (0 < n <= MAX_HANDSHAKE_BYTES and b"pickle-protocol" in body):
            raise EngineError(f"--scheduler {address}: what answers there is not a Dask scheduler (it sent "
                              f"{head[:8]!r}...)")
    finally:
        sock.close()


class Engine:
    """Context manager around a dask Client; ``run`` streams row records as runs complete."""

    _live: set = set()  # engines in use (a test finds the cluster of a running campaign through it)

    def __init__(self, workers: int | None = None, scheduler: str | None = None, connect_timeout_s: float = 10.0):
        self.workers = workers or os.cpu_count() or 1
        self.scheduler = scheduler
        self.connect_timeout_s = connect_timeout_s
        self.client = None
        self.cluster = None
        self.inflight: dict = {}
        self._log_level: int | None = None

    def __enter__(self) -> "Engine":
        import dask
        from distributed import Client, LocalCluster
        if self.scheduler is not None:
            address = scheduler_address(self.scheduler)
            _probe(address, self.connect_timeout_s)
            try:
                self.client = Client(address, timeout=f"{self.connect_timeout_s}s")
            except (OSError, TimeoutError, ValueError) as exc:
                raise EngineError(f"--scheduler {self.scheduler}: cannot connect ({exc})") from None
            try:
                self.client.wait_for_workers(1, timeout=WAIT_FOR_WORKERS_S)
            except TimeoutError:
                self.client.close()
                raise EngineError(f"--scheduler {self.scheduler}: no workers joined within "
                                  f"{WAIT_FOR_WORKERS_S:g} s (start `dask worker {self.scheduler}`)") from None
        else:
            # silence_logs quiets distributed's own stream handlers only: its INFO records still reach
            # the root logger, so under pytest every failed campaign test's "Captured log call" was ~30
            # lines of scheduler and nanny chatter. The in-process scheduler's loggers at the same
            # level for the engine's life (restored at exit)
            log = logging.getLogger("distributed")
            self._log_level = log.level
            log.setLevel(logging.CRITICAL)
            with dask.config.set({"distributed.scheduler.allowed-failures": 0,
                                  "distributed.worker.daemon": False}), self._restore_logs_if_raised():
                self.cluster = LocalCluster(n_workers=self.workers, threads_per_worker=1, processes=True,
                                            host="127.0.0.1", scheduler_port=0, dashboard_address=":0",
                                            # CRITICAL: a worker's heartbeat racing the cluster's close logs an
                                            # ERROR traceback at the user; a task's own failure reaches us
                                            # through its future and becomes the row's error
                                            silence_logs=logging.CRITICAL, env=dict(_BLAS_ENV),
                                            # Ctrl-C is the campaign process's to handle, not a
                                            # worker's (no worker traceback): harness.campaign.worker_init
                                            preload=["harness.campaign.worker_init"])
                self.client = Client(self.cluster)
        try:
            self.client.run_on_scheduler(_no_retries)
            self.client.register_plugin(_pin_plugin())
        except BaseException:
            self.__exit__()
            raise
        Engine._live.add(self)
        return self

    @contextlib.contextmanager
    def _restore_logs_if_raised(self):
        try:
            yield
        except BaseException:
            self.__exit__()
            raise

    def __exit__(self, *exc) -> None:
        Engine._live.discard(self)
        self.cancel()
        if self.client is not None:
            self.client.close()
        if self.cluster is not None:
            self.cluster.close()
        if self._log_level is not None:
            logging.getLogger("distributed").setLevel(self._log_level)
            self._log_level = None

    def slots(self) -> int:
        return max(1, sum(self.client.nthreads().values()))

    def cancel(self) -> None:
        if self.client is not None and self.inflight:
            try:
                self.client.cancel(list(self.inflight))
            except Exception:  # the cluster may already be going down
                pass
        self.inflight = {}

    def run(self, cases: Iterable[Case], on_row: Callable[[dict], None]) -> None:
        """Fly every case, at most one per worker thread at a time; call ``on_row`` as each finishes.
        A KeyboardInterrupt propagates after in-flight tasks are cancelled (rows already given are kept)."""
        from distributed import as_completed
        from distributed.scheduler import KilledWorker
        todo = iter(cases)
        ac = as_completed()

        def fill() -> None:
            n = self.slots()
            while len(self.inflight) < n:
                case = next(todo, None)
                if case is None:
                    return
                fut = self.client.submit(fly_case, case, key=f"fly-{case.row_id}-{case.digest[:12]}", pure=False)
                self.inflight[fut] = case
                ac.add(fut)

        try:
            fill()
            for fut in ac:
                case = self.inflight.pop(fut, None)
                if case is None:
                    continue
                try:
                    row = fut.result()
                except KilledWorker as exc:
                    row = lost_row(case, f"worker process died while flying this run ({exc})")
                except CancelledError:
                    continue
                except Exception as exc:  # a task that raised (should not happen: fly_case catches)
                    row = lost_row(case, f"{type(exc).__name__}: {exc}")
                fut.release()
                on_row(row)
                fill()
        except KeyboardInterrupt:
            self.cancel()
            raise
