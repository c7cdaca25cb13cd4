"""``kill -9`` of a real ``studio serve`` process mid-upload and mid-save, then a restart.

Each round starts the server on a dataset folder (127.0.0.1 only), sends at once a
120-recording NinaPro upload, a large multipart body trickling in over a raw socket, and a
stream of ``POST /api/sessions``, and kills the process (SIGKILL, by its pid) at a
different moment each round. Then the start-up clean-up
(:func:`studio.recordings.staging.clean_leftovers`) runs and the server restarts, and:

- nothing is lost: every recording and session the server acknowledged is there, the
  original recordings untouched;
- nothing is left over: no ``.upload-*`` staging folder, no ``*.tmp`` file;
- nothing is half-visible: each upload's 120 recordings are all there or none, also to an
  observer reading the folder while the server moves them.

Rounds are bounded in number and each wait in time.
"""

from __future__ import annotations

import http.client
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
import uuid
from pathlib import Path

import numpy as np
import pytest
from bad_files import mat_bytes

from studio.recordings.dataset import visible_files
from studio.recordings.staging import STAGING_PREFIX, clean_leftovers

REPO = Path(__file__).resolve().parents[1]
DEMO = REPO / "sessions" / "demo"
HOST = "127.0.0.1"
MOVEMENTS, REPS, ROWS = 12, 10, 12
BATCH = MOVEMENTS * REPS
KILL_AFTER: tuple[float | str | None, ...] = (0.4, 1.2, "staged", None)
"""When each round kills: seconds after the upload starts; "staged": once half the batch is
written in the staging folder; None: after the upload's answer."""
START_TIMEOUT = 90.0


def ninapro_upload(seed: int) -> bytes:
    """A NinaPro .mat of 12 movements x 10 repetitions (120 recordings), content by seed."""
    rng = np.random.default_rng(seed)
    n = MOVEMENTS * REPS * (ROWS + 3) + 3
    stim, rep = np.zeros((n, 1)), np.zeros((n, 1))
    row = 3
    for m in range(1, MOVEMENTS + 1):
        for r in range(1, REPS + 1):
            stim[row : row + ROWS], rep[row : row + ROWS] = m, r
            row += ROWS + 3
    glove = rng.uniform(60, 190, (n, 22))
    return mat_bytes(
        {"glove": glove, "restimulus": stim, "rerepetition": rep, "subject": np.array([[seed]])}
    )


def free_port() -> int:
    with socket.socket() as s:
        s.bind((HOST, 0))
        return s.getsockname()[1]


class Server:
    """One ``python -m studio serve`` process on ``data``; killed with SIGKILL by its pid."""

    def __init__(self, data: Path, sessions: Path, log: Path) -> None:
        self.port = free_port()
        self.log = open(log, "ab")  # noqa: SIM115 - closed in kill()
        self.proc = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "studio",
                "serve",
                "--data",
                str(data),
                "--port",
                str(self.port),
                "--no-viewer",
                "--sessions-dir",
                str(sessions),
                "--host",
                HOST,
            ],
            stdout=self.log,
            stderr=subprocess.STDOUT,
            cwd=REPO,
        )
        deadline = time.monotonic() + START_TIMEOUT
        while time.monotonic() < deadline:
            if self.proc.poll() is not None:
                pytest.fail(f"studio serve exited with {self.proc.returncode}; see {log}")
            try:
                if self.request("GET", "/api/recordings", timeout=2)[0] == 200:
                    return
            except OSError:
                time.sleep(0.2)
        self.kill()
        pytest.fail(f"studio serve did not answer within {START_TIMEOUT} s; see {log}")

    def request(
        self,
        method: str,
        path: str,
        body: bytes | None = None,
        headers: dict | None = None,
        timeout: float = 60,
    ) -> tuple[int, dict]:
        conn = http.client.HTTPConnection(HOST, self.port, timeout=timeout)
        try:
            conn.request(method, path, body=body, headers=headers or {})
            response = conn.getresponse()
            return response.status, json.loads(response.read() or b"{}")
        finally:
            conn.close()

    def kill(self) -> None:
        if self.proc.poll() is None:
            os.kill(self.proc.pid, signal.SIGKILL)
        self.proc.wait(timeout=30)
        self.log.close()


def multipart(filename: str, data: bytes, fields: dict[str, str]) -> tuple[bytes, str]:
    """A multipart/form-data body with one file and some fields; and its content type."""
    boundary = uuid.uuid4().hex
    parts = [
        f'--{boundary}\r\nContent-Disposition: form-data; name="{k}"\r\n\r\n{v}\r\n'.encode()
        for k, v in fields.items()
    ]
    parts.append(
        f'--{boundary}\r\nContent-Disposition: form-data; name="file"; filename="{filename}"\r\n'
        "Content-Type: application/octet-stream\r\n\r\n".encode()
        + data
        + b"\r\n"
    )
    parts.append(f"--{boundary}--\r\n".encode())
    return b"".join(parts), f"multipart/form-data; boundary={boundary}"


def upload(server: Server, data: bytes, outcome: dict) -> None:
    body, ctype = multipart("batch.mat", data, {"format": "ninapro"})
    try:
        outcome["status"], outcome["body"] = server.request(
            "POST", "/api/recordings", body, {"Content-Type": ctype}
        )
    except (OSError, http.client.HTTPException, ValueError) as exc:
        outcome["error"] = repr(exc)


def trickle(server: Server, stop: threading.Event) -> None:
    """A 16 MiB upload sent 64 KiB at a time over a raw socket until the server dies."""
    body, ctype = multipart("slow.mcap", bytes(16 * 2**20), {})
    head = (
        f"POST /api/recordings HTTP/1.1\r\nHost: {HOST}:{server.port}\r\n"
        f"Content-Type: {ctype}\r\nContent-Length: {len(body)}\r\n\r\n"
    ).encode()
    try:
        with socket.create_connection((HOST, server.port), timeout=5) as sock:
            sock.sendall(head)
            for k in range(0, len(body), 65536):
                if stop.is_set():
                    return
                sock.sendall(body[k : k + 65536])
                time.sleep(0.01)
    except OSError:
        return


def save_sessions(server: Server, prefix: str, stop: threading.Event, saved: list) -> None:
    """``POST /api/sessions`` in a loop until the server dies; acknowledged names kept."""
    for k in range(200):
        if stop.is_set():
            return
        name = f"{prefix}_{k:03d}"
        payload = json.dumps({"name": name, "parameters": {"c": k, "pad": "x" * 20000}})
        try:
            status, _ = server.request(
                "POST",
                "/api/sessions",
                payload.encode(),
                {"Content-Type": "application/json"},
                timeout=10,
            )
        except (OSError, http.client.HTTPException, ValueError):
            return
        if status == 200:
            saved.append(name)


def observe(folder: Path, stop: threading.Event, seen: list) -> None:
    """Count, as a reader of the folder would, the recordings of each upload's subject."""
    while not stop.is_set():
        counts: dict[str, int] = {}
        for path in visible_files(folder):
            subject = path.name.split("__")[1] if path.name.count("__") == 2 else ""
            counts[subject] = counts.get(subject, 0) + 1
        seen.append(counts)
        time.sleep(0.005)


def wait_until_staged(folder: Path, n: int, timeout: float) -> None:
    """Return once ``n`` files of a batch are written in a staging folder (or on timeout)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if len(list(folder.glob(f"{STAGING_PREFIX}*/out/*.mcap"))) >= n:
            return
        time.sleep(0.01)


def leftovers(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name.startswith((STAGING_PREFIX, ".")))


@pytest.fixture
def folders(tmp_path) -> tuple[Path, Path]:
    data, sessions = tmp_path / "data", tmp_path / "sessions"
    data.mkdir()
    sessions.mkdir()
    for path in sorted(DEMO.glob("cylinder__op1__0[0-2].mcap")):
        shutil.copy(path, data / path.name)
    return data, sessions


def test_kill_9_mid_upload_and_mid_save_loses_nothing_and_leaves_nothing(folders, tmp_path):
    data, sessions = folders
    originals = {p.name: p.read_bytes() for p in data.glob("*.mcap")}
    acknowledged_batches: list[str] = []
    acknowledged_sessions: list[str] = []
    started = time.monotonic()
    for round_, kill_after in enumerate(KILL_AFTER):
        server = Server(data, sessions, tmp_path / "serve.log")
        stop, outcome, seen, saved = threading.Event(), {}, [], []
        threads = [
            threading.Thread(target=upload, args=(server, ninapro_upload(100 + round_), outcome)),
            threading.Thread(target=trickle, args=(server, stop)),
            threading.Thread(target=save_sessions, args=(server, f"r{round_}", stop, saved)),
            threading.Thread(target=observe, args=(data, stop, seen)),
        ]
        for t in threads:
            t.start()
        if kill_after is None:
            threads[0].join(timeout=120)
        elif kill_after == "staged":
            wait_until_staged(data, BATCH // 2, timeout=60)
        else:
            time.sleep(kill_after)
        server.kill()
        stop.set()
        for t in threads:
            t.join(timeout=30)
        subject = f"S{100 + round_}"
        if outcome.get("status") == 201:
            assert len(outcome["body"]["added"]) == BATCH
            acknowledged_batches.append(subject)
        acknowledged_sessions += saved
        # nothing half-visible, even while the server was moving the files in
        assert {counts.get(subject, 0) for counts in seen} <= {0, BATCH}, round_

        done = clean_leftovers(data)  # what start-up does
        clean_leftovers(sessions)
        if kill_after == "staged":  # the kill came mid-save: the staging folder is removed
            assert any("not committed" in line for line in done), done
        assert leftovers(data) == [] and leftovers(sessions) == []
        counts = {}
        for path in data.glob("*.mcap"):
            s = path.name.split("__")[1]
            counts[s] = counts.get(s, 0) + 1
        assert counts.get(subject, 0) in (0, BATCH), counts  # all or nothing across the crash
        for acked in acknowledged_batches:
            assert counts.get(acked) == BATCH, (acked, counts)  # nothing acknowledged lost
        for name, content in originals.items():
            assert (data / name).read_bytes() == content
        for name in acknowledged_sessions:
            json.loads((sessions / f"{name}.studio.json").read_text())  # whole, valid JSON
        for path in sessions.glob("*.studio.json"):
            json.loads(path.read_text())  # no session file half-written
        assert time.monotonic() - started < 240

    server = Server(data, sessions, tmp_path / "serve.log")  # the restarted server sees it all
    try:
        status, body = server.request("GET", "/api/recordings")
        assert status == 200 and body["load_errors"] == {}
        assert len(body["recordings"]) == len(list(data.glob("*.mcap")))
        status, listing = server.request("GET", "/api/sessions")
        assert status == 200 and listing.get("unreadable", {}) in ({}, [])
    finally:
        server.kill()
    assert acknowledged_batches, "no round let an upload finish: the test proved nothing"
    assert len(acknowledged_sessions) > 0


COMMIT_SCRIPT = """
import os, sys, time
from pathlib import Path
from studio.recordings import staging
real_replace = os.replace
def slow_replace(src, dst):
    real_replace(src, dst)
    print("moved", flush=True)
    time.sleep(0.05)
staging.os.replace = slow_replace
staging.commit_batch(Path(sys.argv[1]), Path(sys.argv[2]), sys.argv[3:])
"""


def test_kill_9_mid_commit_is_completed_at_start_up(tmp_path, folders):
    """A process killed between the renames of a committed batch: readers see none of the
    batch, and the start-up clean-up moves the rest in (the whole batch appears)."""
    from studio.recordings.mcap_io import read_recording, write_recording
    from studio.recordings.staging import FILES_DIR, new_staging

    data, _ = folders
    before = sorted(p.name for p in data.glob("*.mcap"))
    staging = new_staging(data)
    rec = read_recording(data / before[0])
    names = [f"batch__{k:02d}.mcap" for k in range(20)]
    for k, name in enumerate(names):
        write_recording(staging / FILES_DIR / name, rec.replace(demo_index=k), frames_fn=None)
    proc = subprocess.Popen(
        [sys.executable, "-c", COMMIT_SCRIPT, str(staging), str(data), *names],
        stdout=subprocess.PIPE,
        cwd=REPO,
    )
    assert proc.stdout is not None
    for _ in range(6):  # the manifest's rename (the commit point), then 5 files
        assert proc.stdout.readline() == b"moved\n"
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait(timeout=30)
    moved = [n for n in names if (data / n).exists()]
    assert 5 <= len(moved) < len(names)  # cut mid-commit
    assert [p.name for p in visible_files(data)] == before  # none of the batch is visible
    done = clean_leftovers(data)
    assert done == [f"completed batch {staging.name}: moved {20 - len(moved)} file(s) into {data}"]
    assert sorted(p.name for p in visible_files(data)) == sorted(before + names)
    assert leftovers(data) == []


EDIT_SCRIPT = """
import os, sys, time
from pathlib import Path
from studio.dataset_store import DatasetStore
from studio.recordings import edits, staging
folder, rec_id, new_id, point = Path(sys.argv[1]), sys.argv[2], sys.argv[3], sys.argv[4]
real_write, real_replace = edits.write_recording, os.replace
def stop(what):
    print(what, flush=True)
    time.sleep(60)  # killed here
def write(path, rec):
    real_write(path, rec)
    if point == "staged":
        stop("staged")
def replace(src, dst):
    real_replace(src, dst)
    if point == "moved" and Path(dst) == folder / f"{new_id}.mcap":
        stop("moved")
edits.write_recording = write
staging.os.replace = replace
store = DatasetStore(folder, warm=False)
store.edit(rec_id, new_id, label="relabelled")
print("done", flush=True)
"""


@pytest.mark.parametrize("point", ["staged", "moved"])
def test_kill_9_mid_relabel_and_rename_keeps_one_whole_recording(tmp_path, folders, point):
    """A process killed while it relabels and renames a recording: before the commit point
    (the new file written in staging) the old recording stays; after it (the new file moved
    in, the old one not yet removed) readers see the old one only, and the start-up clean-up
    finishes the change. Never both, never neither, never part of one."""
    from studio.recordings.mcap_io import read_recording

    data, _ = folders
    old_id = sorted(p.stem for p in data.glob("*.mcap"))[0]
    old_bytes = (data / f"{old_id}.mcap").read_bytes()
    others = sorted(p.name for p in data.glob("*.mcap") if p.stem != old_id)
    proc = subprocess.Popen(
        [sys.executable, "-c", EDIT_SCRIPT, str(data), old_id, "renamed", point],
        stdout=subprocess.PIPE,
        cwd=REPO,
    )
    assert proc.stdout is not None
    assert proc.stdout.readline() == f"{point}\n".encode()
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait(timeout=30)
    seen = [p.name for p in visible_files(data)]
    assert seen == sorted([*others, f"{old_id}.mcap"])  # the old recording, whole, only
    assert (data / f"{old_id}.mcap").read_bytes() == old_bytes
    clean_leftovers(data)
    assert leftovers(data) == []
    names = sorted(p.name for p in data.glob("*.mcap"))
    if point == "staged":  # not committed: as if it never started
        assert names == sorted([*others, f"{old_id}.mcap"])
        assert (data / f"{old_id}.mcap").read_bytes() == old_bytes
    else:  # committed: finished at start-up
        assert names == sorted([*others, "renamed.mcap"])
        new = read_recording(data / "renamed.mcap")
        old = read_recording_bytes(old_bytes, tmp_path)
        assert new.label == "relabelled" and new.content_hash == old.content_hash


def read_recording_bytes(raw: bytes, tmp_path: Path):
    from studio.recordings.mcap_io import read_recording

    path = tmp_path / "old.mcap"
    path.write_bytes(raw)
    return read_recording(path)
