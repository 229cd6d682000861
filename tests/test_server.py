"""The local static server: a browser that hangs up mid-file is not an error worth a traceback."""

from __future__ import annotations

import socket
import time
from pathlib import Path

import pytest

from webagent.tasks.server import StaticServer


def test_a_client_that_hangs_up_mid_file_prints_nothing(tmp_path: Path, capfd: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "big.bin").write_bytes(b"x" * (8 << 20))
    server = StaticServer(tmp_path)
    try:
        for _ in range(5):
            with socket.create_connection(("127.0.0.1", server.port)) as conn:
                conn.setsockopt(socket.SOL_SOCKET, socket.SO_LINGER, b"\x01\x00\x00\x00\x00\x00\x00\x00")
                conn.sendall(b"GET /big.bin HTTP/1.1\r\nHost: x\r\n\r\n")
                conn.recv(1024)
        time.sleep(0.5)
    finally:
        server.close()
    assert "Traceback" not in capfd.readouterr().err
