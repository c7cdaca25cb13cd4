"""CI: the studio as a user installs it. Builds the wheel, installs it (not editable) into a
fresh virtual environment (dependencies from the package registry), starts ``studio serve``
from that environment on a small generated dataset and checks that ``/`` is the page.

Run from anywhere: ``.venv/bin/python .ci/check_wheel.py`` (``--keep`` keeps the temporary
folder). Exits non-zero with a message on the first failed check.
"""

from __future__ import annotations

import argparse
import json
import re
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
import urllib.error
import urllib.request
import zipfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
PAGE = REPO / "frontend_static"
START_TIMEOUT = 120.0  # seconds for `studio serve` to answer


def fail(message: str) -> None:
    print(f"check_wheel: FAIL: {message}", file=sys.stderr, flush=True)
    sys.exit(1)


def step(message: str, started: float) -> None:
    print(f"check_wheel: [{time.monotonic() - started:5.1f} s] {message}", flush=True)


def run(*cmd: str | Path, cwd: Path) -> str:
    done = subprocess.run(
        [str(c) for c in cmd], cwd=cwd, capture_output=True, text=True, check=False
    )
    if done.returncode != 0:
        fail(f"{' '.join(map(str, cmd))} exited {done.returncode}:\n{done.stdout}{done.stderr}")
    return done.stdout


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def get(url: str) -> tuple[int, dict[str, str], bytes]:
    try:
        with urllib.request.urlopen(url, timeout=10) as r:
            return r.status, dict(r.headers), r.read()
    except urllib.error.HTTPError as exc:
        return exc.code, dict(exc.headers), exc.read()


def check_wheel_contents(wheel: Path) -> None:
    """Every source package and every page file is in the wheel."""
    names = set(zipfile.ZipFile(wheel).namelist())
    missing = [
        init.parent.relative_to(REPO).as_posix().replace("/", ".")
        for init in sorted((REPO / "studio").rglob("__init__.py"))
        if init.relative_to(REPO).as_posix() not in names
    ]
    if missing:
        fail(
            f"the wheel lacks the packages {missing}: add them to [tool.setuptools] packages "
            "in pyproject.toml"
        )
    page = [p.relative_to(PAGE).as_posix() for p in sorted(PAGE.rglob("*")) if p.is_file()]
    absent = [name for name in page if f"studio/_page/{name}" not in names]
    if "index.html" not in page or absent:
        fail(f"the wheel lacks page files {absent or ['index.html']} (studio/_page/)")


def serve_and_check(venv: Path, data: Path, n_recordings: int, work: Path, started: float) -> None:
    port = free_port()
    log = work / "serve.log"
    with log.open("w") as out:
        server = subprocess.Popen(
            [venv / "bin" / "studio", "serve", "--port", str(port), "--data", data]
            + ["--viser-port", "0"],
            cwd=work,
            stdout=out,
            stderr=subprocess.STDOUT,
        )
    try:
        base = f"http://127.0.0.1:{port}"
        deadline = time.monotonic() + START_TIMEOUT
        while True:
            if server.poll() is not None:
                fail(f"studio serve exited {server.returncode}:\n{log.read_text()}")
            try:
                status, headers, body = get(f"{base}/")
                break
            except OSError:
                if time.monotonic() > deadline:
                    fail(f"studio serve did not answer within {START_TIMEOUT:.0f} s")
                time.sleep(0.3)
        step(f"studio serve answers on port {port}", started)
        index = (PAGE / "index.html").read_bytes()
        if status != 200 or body != index:
            fail(f"GET / is {status} {headers.get('content-type')}, not the page: {body[:200]!r}")
        status, _, body = get(f"{base}/static/app.js")
        if status != 200 or body != (PAGE / "app.js").read_bytes():
            fail(f"GET /static/app.js is {status}, not the page's module: {body[:200]!r}")
        status, _, body = get(f"{base}/static/canvas_plot.js")
        if status != 200 or body != (PAGE / "canvas_plot.js").read_bytes():
            fail(f"GET /static/canvas_plot.js is {status}, not the plots' renderer: {body[:200]!r}")
        status, _, body = get(f"{base}/api/recordings")
        if status != 200 or len(json.loads(body)["recordings"]) != n_recordings:
            fail(f"GET /api/recordings is {status}, not {n_recordings} recordings: {body[:200]!r}")
        status, _, body = get(f"{base}/api/config")
        if status != 200 or not json.loads(body)["viewer"]["enabled"]:
            fail(f"GET /api/config is {status} or the 3D viewer is off: {body[:300]!r}")
        viewer = re.search(rb"3D viewer on (http://\S+/)", log.read_bytes())
        if viewer is None:
            fail(f"studio serve did not report its 3D viewer:\n{log.read_text()}")
        status, _, body = get(viewer.group(1).decode().replace("[::1]", "127.0.0.1"))
        if status != 200 or b"<html" not in body.lower():
            fail(f"the 3D viewer ({viewer.group(1).decode()}) answers {status}")
        step("/ is the page; its modules, /api and the 3D viewer answer", started)
    finally:
        server.send_signal(signal.SIGINT)
        try:
            server.wait(timeout=20)
        except subprocess.TimeoutExpired:
            server.kill()
            server.wait()
    if server.returncode not in (0, -signal.SIGINT, 130):
        fail(f"studio serve stopped with {server.returncode}:\n{log.read_text()}")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--keep", action="store_true", help="keep the temporary folder")
    args = parser.parse_args()
    started = time.monotonic()
    work = Path(tempfile.mkdtemp(prefix="studio-wheel-"))
    try:
        dist = work / "dist"
        run(sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "-w", dist, REPO, cwd=work)
        (wheel,) = dist.glob("grasp_studio-*.whl")
        check_wheel_contents(wheel)
        step(f"built {wheel.name}", started)
        venv = work / "venv"
        run(sys.executable, "-m", "venv", venv, cwd=work)
        python = venv / "bin" / "python"
        run(python, "-m", "pip", "install", "-q", "--disable-pip-version-check", wheel, cwd=work)
        step("installed it into a fresh virtual environment", started)
        where = run(python, "-c", "import studio; print(studio.__file__)", cwd=work).strip()
        if not Path(where).is_relative_to(venv):
            fail(f"the fresh environment imports studio from {where}, not from the wheel")
        data = work / "data"
        small = ("--operators", "1", "--demos", "1", "--json")
        made = run(venv / "bin" / "studio", "demo", "--out", data, *small, cwd=work)
        n_recordings = json.loads(made)["recordings"]
        step(f"generated {n_recordings} demo recordings with the installed studio", started)
        serve_and_check(venv, data, n_recordings, work, started)
        step("OK", started)
        return 0
    finally:
        if args.keep:
            print(f"check_wheel: kept {work}")
        else:
            shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())
