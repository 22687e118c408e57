"""Campaigns on a real cluster: a stock `dask scheduler` and `dask worker` on 127.0.0.1 (started and torn
down here); --scheduler addresses checked before connecting; what answers there must be Dask (issue 27)."""

import json
import os
import signal
import socket
import subprocess
import threading
import time

import pytest

from campaign_common import BIN, FOUR, ROOT, free_port, write_toml
from harness.campaign import store
from harness.cli import main


def test_campaign_on_a_stock_dask_scheduler_and_worker(tmp_path):
    port = free_port()
    addr = f"tcp://127.0.0.1:{port}"
    env = {**os.environ, "PYTHONPATH": str(ROOT), "OPENBLAS_NUM_THREADS": "1"}
    procs = [subprocess.Popen([str(BIN / "dask"), "scheduler", "--host", "127.0.0.1", "--port", str(port),
                               "--no-dashboard"], env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                              start_new_session=True)]
    try:
        deadline = time.monotonic() + 60
        while True:  # the scheduler is listening
            try:
                socket.create_connection(("127.0.0.1", port), timeout=1).close()
                break
            except OSError:
                assert time.monotonic() < deadline, "dask scheduler did not start"
                time.sleep(0.2)
        procs.append(subprocess.Popen([str(BIN / "dask"), "worker", addr, "--nworkers", "2", "--nthreads", "1",
                                       "--no-dashboard", "--host", "127.0.0.1"], env=env, stdout=subprocess.DEVNULL,
                                      stderr=subprocess.DEVNULL, start_new_session=True))
        p = write_toml(tmp_path, FOUR)
        out = tmp_path / "out"
        assert main(["campaign", str(p), "--out", str(out), "--scheduler", addr]) == 0
        df = store.read_frame(out)
        assert len(df) == 4 and set(df.status) == {"completed"}
        assert json.loads((out / "campaign.json").read_text())["scheduler"] == addr
    finally:
        for proc in reversed(procs):
            try:
                os.killpg(proc.pid, signal.SIGTERM)
            except ProcessLookupError:
                pass
        for proc in reversed(procs):
            try:
                proc.wait(timeout=15)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait(timeout=5)


def test_unreachable_scheduler_is_a_user_error(tmp_path, capsys):
    p = write_toml(tmp_path, FOUR)
    code = main(["campaign", str(p), "--out", str(tmp_path / "o"), "--scheduler", f"tcp://127.0.0.1:{free_port()}"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "cannot connect" in err[0]



# ---- --scheduler: checked before connecting; what answers must be a Dask scheduler (issue 27) ---------------

@pytest.mark.parametrize("addr,expect", [
    ("tcp://127.0.0.1:99999", "Port out of range"), ("tcp://[::1:8786", "Invalid IPv6 URL"),
    ("tls://127.0.0.1:8786", "the tls:// transport is not supported"), ("inproc://x", "inproc:// transport"),
    ("tcp://127.0.0.1:abc", "Port could not be cast"), ("", "empty"), ("tcp://:8786", "no host"),
    ("tcp://127.0.0.1", "no port"), ("tcp://127.0.0.1:0", "port 0 is not in 1..65535"),
    ("tcp://h_x:1", "not a host name"), ("tcp://user@host:1", "only a host and a port")])
def test_bad_scheduler_addresses_are_refused_before_connecting(tmp_path, capsys, addr, expect):
    p = write_toml(tmp_path, FOUR)
    assert main(["campaign", str(p), "--out", str(tmp_path / "o"), "--scheduler", addr]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and expect in err and "--scheduler" in err, err
    assert not (tmp_path / "o").exists()  # refused while parsing the flags


def _silent_listener():
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    s.listen(4)
    return s, f"tcp://127.0.0.1:{s.getsockname()[1]}", s.close


def _http_server():
    import http.server
    httpd = http.server.HTTPServer(("127.0.0.1", 0), http.server.BaseHTTPRequestHandler)
    threading.Thread(target=httpd.serve_forever, daemon=True).start()
    return httpd, f"tcp://127.0.0.1:{httpd.server_address[1]}", lambda: (httpd.shutdown(), httpd.server_close())


@pytest.mark.parametrize("server,expect", [(_silent_listener, "sent no Dask handshake within 1 s"),
                                           (_http_server, "sent no Dask handshake within 1 s")])
def test_what_answers_at_the_scheduler_address_must_be_dask(server, expect):
    """A silent TCP listener or an HTTP server (which waits for a request): refused within the
    handshake wait, before the Dask client writes a byte (it would read an HTTP reply's first 8
    bytes as a 3-EiB frame length)."""
    from harness.campaign.engine import Engine, EngineError
    _, addr, stop = server()
    try:
        t0 = time.monotonic()
        with pytest.raises(EngineError, match=expect):
            with Engine(scheduler=addr, connect_timeout_s=1.0):
                pass
        assert time.monotonic() - t0 < 10
    finally:
        stop()


def test_a_service_that_speaks_first_but_is_not_dask_is_refused():
    from harness.campaign.engine import EngineError, _probe
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    s.listen(1)

    def serve():
        conn, _ = s.accept()
        conn.sendall(b"SSH-2.0-OpenSSH_9.6\r\n")
        time.sleep(2)
        conn.close()

    threading.Thread(target=serve, daemon=True).start()
    try:
        with pytest.raises(EngineError, match="not a Dask scheduler"):
            _probe(f"tcp://127.0.0.1:{s.getsockname()[1]}", 5.0)
    finally:
        s.close()
