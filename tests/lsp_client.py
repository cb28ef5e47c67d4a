"""One stdio client for the language server, shared by its tests (tests/test_lsp.py,
tests/test_lsp_robust.py) and its fuzz campaign (benchmarks/fuzz_lsp.py): a real
``python -m endocrine lsp`` subprocess, JSON-RPC with Content-Length framing over its stdin
and stdout, every message it sends read by a thread (:meth:`LspProcess.on_message`), its
stderr kept line by line (:attr:`LspProcess.stderr`)."""
from __future__ import annotations

import json
import os
import queue
import subprocess
import sys
import threading
from pathlib import Path


def frame(body: bytes | dict, delta: int = 0) -> bytes:
    """A message as it goes on the wire; ``delta`` makes the Content-Length wrong by that many bytes."""
    if isinstance(body, dict):
        body = json.dumps(body).encode("utf-8")
    return b"Content-Length: %d\r\n\r\n" % (len(body) + delta) + body


class LspProcess:
    """The server in a subprocess (started in ``cwd``). Messages from it go to
    :meth:`on_message` (by default: appended to :attr:`seen` and put on :attr:`msgs`)."""

    def __init__(self, cwd: str | Path):
        self.proc = subprocess.Popen([sys.executable, "-m", "endocrine", "lsp"], stdin=subprocess.PIPE,
                                     stdout=subprocess.PIPE, stderr=subprocess.PIPE, cwd=cwd,
                                     env={**os.environ, "PYTHONUNBUFFERED": "1"})
        self.msgs: "queue.Queue[dict]" = queue.Queue()
        self.stderr: list[str] = []
        self.seen: list[dict] = []              # every message, in order
        threading.Thread(target=self._read, daemon=True).start()
        threading.Thread(target=self._err, daemon=True).start()

    def on_message(self, msg: dict):
        self.seen.append(msg)
        self.msgs.put(msg)

    def _read(self):
        out = self.proc.stdout
        while True:
            headers = {}
            while True:
                line = out.readline()
                if not line:
                    return
                line = line.decode("ascii", "replace").strip()
                if not line:
                    break
                k, _, v = line.partition(":")
                headers[k.strip().lower()] = v.strip()
            self.on_message(json.loads(out.read(int(headers["content-length"]))))

    def _err(self):
        for line in self.proc.stderr:
            self.stderr.append(line.decode("utf-8", "replace"))

    def write(self, data: bytes):
        self.proc.stdin.write(data)
        self.proc.stdin.flush()

    def send(self, msg: dict, delta: int = 0):
        self.write(frame(msg, delta))

    def close(self, shutdown_id: int = 99999):
        """Shut the server down (``shutdown``, ``exit``; killed if it has not exited 10 s later)."""
        if self.proc.poll() is None:
            try:
                self.send({"jsonrpc": "2.0", "id": shutdown_id, "method": "shutdown"})
                self.send({"jsonrpc": "2.0", "method": "exit"})
                self.proc.wait(timeout=10)
            except (OSError, subprocess.TimeoutExpired):
                self.proc.kill()
                self.proc.wait(timeout=10)
        for f in (self.proc.stdin, self.proc.stdout, self.proc.stderr):
            try:
                f.close()
            except OSError:
                pass
