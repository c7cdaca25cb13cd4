"""Drive a running studio server over its REST API.

Shows that the web studio's REST API does what the Python API does, from any language: the
script starts ``studio serve`` on a free port of 127.0.0.1 (without the 3D viewer), waits
until it answers, fits a library of every grasp (``POST /api/fit/all`` with model
parameters by their REST names, ``{"c": 10}``), lists the models (``GET /api/models``),
classifies a stored recording (``POST /api/classify``, form field ``recording_id``) and
prints the held-out answer, then stops the server. Every request carries the header
``studio-session``, which selects the caller's own library on the server.

It needs nothing but the standard library (``urllib``); the API's documentation is at
``/docs`` of a running server.

Run it::

    python examples/04_drive_server_over_rest.py                  # start a server, then stop it
    python examples/04_drive_server_over_rest.py --recording hammer__op2__01 -c 8
    python examples/04_drive_server_over_rest.py --url http://127.0.0.1:8000   # a running one
"""

from __future__ import annotations

import argparse
import contextlib
import json
import socket
import subprocess
import sys
import tempfile
import time
import urllib.error
import urllib.parse
import urllib.request
from collections.abc import Iterator
from pathlib import Path
from typing import Any

DEMO = Path(__file__).resolve().parent.parent / "sessions" / "demo"
SESSION = "example-04"


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument(
        "dataset",
        nargs="?",
        type=Path,
        default=DEMO,
        help=f"dataset folder the started server serves (default {DEMO})",
    )
    p.add_argument("--url", help="use the server at this URL instead of starting one")
    p.add_argument("-c", "--clusters", type=int, default=10, help="c (default 10)")
    p.add_argument(
        "--recording",
        default=None,
        help="recording id to classify (default: the first the server lists)",
    )
    p.add_argument(
        "--timeout", type=float, default=60.0, help="seconds to wait for the server (default 60)"
    )
    return p.parse_args(argv)


class Client:
    """JSON over HTTP with the standard library; every request names our session."""

    def __init__(self, base: str, session: str = SESSION) -> None:
        self.base = base.rstrip("/")
        self.headers = {"studio-session": session, "Accept": "application/json"}

    def request(
        self,
        method: str,
        path: str,
        json_body: Any = None,
        form: dict[str, str] | None = None,
        timeout: float = 120.0,
    ) -> Any:
        headers = dict(self.headers)
        data = None
        if json_body is not None:
            data = json.dumps(json_body).encode()
            headers["Content-Type"] = "application/json"
        elif form is not None:
            data = urllib.parse.urlencode(form).encode()
            headers["Content-Type"] = "application/x-www-form-urlencoded"
        req = urllib.request.Request(self.base + path, data, headers, method=method)
        try:
            with urllib.request.urlopen(req, timeout=timeout) as response:
                return json.loads(response.read())
        except urllib.error.HTTPError as err:  # the studio's errors are JSON with a message
            body = err.read().decode(errors="replace")
            raise RuntimeError(f"{method} {path}: HTTP {err.code}: {body}") from None

    def get(self, path: str) -> Any:
        return self.request("GET", path)

    def post(self, path: str, **kwargs: Any) -> Any:
        return self.request("POST", path, **kwargs)


def free_port(host: str = "127.0.0.1") -> int:
    """A TCP port free on ``host`` right now (OSError if none can be bound)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind((host, 0))
        return s.getsockname()[1]


def wait_until_ready(client: Client, timeout: float, server: subprocess.Popen | None) -> None:
    """Poll ``GET /api/config`` until it answers (or the server process exits)."""
    deadline = time.monotonic() + timeout
    while True:
        if server is not None and server.poll() is not None:
            raise RuntimeError(f"the server exited with code {server.returncode}")
        try:
            client.request("GET", "/api/config", timeout=2.0)
            return
        except (OSError, RuntimeError):
            if time.monotonic() > deadline:
                raise TimeoutError(f"no answer from {client.base} within {timeout:g} s") from None
            time.sleep(0.2)


@contextlib.contextmanager
def started_server(dataset: Path, timeout: float) -> Iterator[Client]:
    """``studio serve`` on a free port of 127.0.0.1, stopped (and its log shown on failure)
    when the block ends."""
    port = free_port()
    command = [sys.executable, "-m", "studio", "serve", "--data", str(dataset)]
    command += ["--host", "127.0.0.1", "--port", str(port), "--no-viewer"]
    with tempfile.TemporaryFile("w+") as log:
        server = subprocess.Popen(command, stdout=log, stderr=subprocess.STDOUT, text=True)
        ok = False
        try:
            client = Client(f"http://127.0.0.1:{port}")
            wait_until_ready(client, timeout, server)
            yield client
            ok = True
        finally:
            server.terminate()
            try:
                server.wait(timeout=10)
            except subprocess.TimeoutExpired:
                server.kill()
                server.wait()
            print("stopped the server")
            if not ok:
                log.seek(0)
                print("server log:\n" + log.read(), file=sys.stderr)


def drive(client: Client, clusters: int, recording: str | None) -> None:
    config = client.get("/api/config")
    print(f"server at {client.base} answers (GET /api/config: {len(config)} entries)")

    fitted = client.post("/api/fit/all", json_body={"c": clusters})
    print(
        f"POST /api/fit/all: {fitted['fitted']} grasps fitted in {fitted['seconds']:.2f} s "
        f"(c = {fitted['library']['spec']['c']})"
    )
    models = client.get("/api/models")
    print(f"GET /api/models: {', '.join(models['library']['grasps'])}")

    if recording is None:
        recording = client.get("/api/recordings")["recordings"][0]["id"]
    (result,) = client.post("/api/classify", form={"recording_id": recording})
    top = result["ranking"][0]
    print(
        f"POST /api/classify {recording}: best {result['best']} "
        f"(its label {result['label'] or '?'}), confidence {top['confidence']:.2f}"
    )
    print(f"  held_out = {result['held_out']}: {result['answer']}")


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    start = time.perf_counter()
    if args.url:
        client = Client(args.url)
        wait_until_ready(client, args.timeout, None)
        drive(client, args.clusters, args.recording)
    else:
        with started_server(args.dataset, args.timeout) as client:
            print(f"started studio serve in {time.perf_counter() - start:.1f} s")
            drive(client, args.clusters, args.recording)
    print(f"done in {time.perf_counter() - start:.1f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
