"""`--scheduler` naming something that is not a Dask scheduler (issue 27, item 4): an HTTP
server there hung `mvcap run` for ever, since Dask's connect timeout ends once TCP connects
and its reading of the handshake has none. Now one line within seconds, nothing written."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def http_server():
    """The port of a plain HTTP server on loopback."""
    port = _free_port()
    server = subprocess.Popen(
        [sys.executable, "-m", "http.server", str(port), "--bind", "127.0.0.1"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        deadline = time.monotonic() + 30
        while socket.socket().connect_ex(("127.0.0.1", port)) != 0:
            assert time.monotonic() < deadline and server.poll() is None
            time.sleep(0.1)
        yield port
    finally:
        server.kill()
        server.wait()


@pytest.fixture
def capture(tracked_run) -> Path:
    return tracked_run[0]


@pytest.mark.parametrize(
    "command, scheme", [("run", "tcp://"), ("run", ""), ("recon", "tcp://"), ("synth", "")]
)
def test_an_http_server_as_scheduler_is_one_line_within_seconds(
    http_server, capture, tmp_path, scheme, command
):
    address = f"{scheme}127.0.0.1:{http_server}"
    out = tmp_path / "out"
    source = ["paper-cg"] if command == "synth" else [str(capture)]
    argv = [command, *source, str(out), "--scheduler", address, "--quiet"]
    start = time.monotonic()
    done = subprocess.run(
        [sys.executable, "-m", "data_tools.cli", *argv],
        env={**os.environ, "PYTHONPATH": str(ROOT)},
        capture_output=True,
        text=True,
        timeout=40,
    )
    assert time.monotonic() - start < 30
    assert done.returncode == 1
    assert done.stderr.splitlines() == [
        f"mvcap {command}: error: --scheduler {address}: something listens there but gave no "
        "Dask handshake within 7 s: is it the address a `dask scheduler` printed?"
    ]
    assert sorted(p.name for p in tmp_path.iterdir()) == []
