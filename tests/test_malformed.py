"""A malformed-file corpus, generated here, fed through the CLI and the REST API.

Every case is a file (or a sensor map) that must be refused: decompression bombs, lying
headers, huge dimensions, NaN and infinities, wrong types, truncations at many offsets,
corrupted bytes, deep and huge JSON, hostile file names. Each must give exit code 2 from
``studio import`` / ``studio info`` / ``studio classify`` and a 4xx from
``POST /api/recordings`` and ``POST /api/classify``, with a message that names the file;
the dataset folder must stay as it was and the server's memory bounded.
"""

from __future__ import annotations

import json
import re
import resource
import shutil
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from bad_files import (
    GIB,
    MIB,
    deep_json,
    lz4_bomb,
    mat_bytes,
    mat_with_dims,
    mat_zlib_bomb,
    mcap_with_chunk,
    ninapro_vars,
    studio_mcap,
    wide_map,
    zstd_bomb,
)
from fastapi.testclient import TestClient

from studio.cli.main import main
from studio.hand.joints import JOINT_NAMES
from studio.recordings.dataset import safe_name
from studio.recordings.mcap_io import write_recording
from studio.recordings.recording import Recording

REPO = Path(__file__).resolve().parents[1]
DEMO = REPO / "sessions" / "demo"
CSV_MAP = {
    "name": "corpus3",
    "time": {"column": "time", "unit": "s"},
    "channels": [
        {"column": "a", "joint": "index_mcp", "gain": 0.5, "unit": "deg"},
        {"column": "b", "joint": "index_pip", "gain": 0.5, "unit": "deg"},
        {"column": "c", "joint": "thumb_mcp", "gain": 0.5, "unit": "deg"},
    ],
}


@dataclass(frozen=True)
class Case:
    """One malformed input: a file with its name, or a sensor map beside a good CSV."""

    name: str
    data: bytes
    kind: str = "file"  # "file" or "map"


def _recording(n: int = 40) -> Recording:
    rng = np.random.default_rng(1)
    t = np.cumsum(rng.uniform(0.008, 0.012, n))
    q = rng.uniform(-0.1, 1.0, (n, len(JOINT_NAMES)))
    return Recording(t=t, q=q, joint_names=tuple(JOINT_NAMES), label="bad", subject="corpus")


def _csv(rows: list[str]) -> bytes:
    return ("time,a,b,c\n" + "\n".join(rows) + "\n").encode()


def _good_csv_rows(n: int = 30) -> list[str]:
    return [f"{k * 0.01:.2f},{20 + k},{30 + k},{10 + k}" for k in range(n)]


def _joint_body(t, positions, names=JOINT_NAMES) -> bytes:
    joints = [{"name": n, "position": p} for n, p in zip(names, positions, strict=False)]
    return json.dumps({"sample_time": t, "joints": joints}).encode()


def _mcap_cases(good: bytes, rec: Recording) -> list[Case]:
    n = rec.n_samples
    bodies = [_joint_body(float(t), q.tolist()) for t, q in zip(rec.t, rec.q, strict=True)]
    cases = [
        Case("zstd_bomb_1GiB.mcap", zstd_bomb(GIB)),
        Case("zstd_liar.mcap", zstd_bomb(64 * MIB, declared=4096)),
        Case("lz4_bomb.mcap", lz4_bomb(32 * MIB)),
        Case("lz4_liar.mcap", lz4_bomb(32 * MIB, declared=4096)),
        Case("brotli_chunk.mcap", mcap_with_chunk(b"x" * 64, "brotli", 64)),
        Case("declares_2_63.mcap", mcap_with_chunk(b"x" * 64, "zstd", 2**63)),
        Case("empty.mcap", b""),
        Case("png_named_mcap.mcap", b"\x89PNG\r\n\x1a\n" + bytes(200)),
        Case("magic_only.mcap", good[:8]),
        Case("magic_twice.mcap", good[:8] * 2),
        Case("no_metadata.mcap", studio_mcap(rec, meta={"": None})),
        Case("unknown_meta_key.mcap", studio_mcap(rec, meta={"evil": '"1"'})),
        Case("joint_names_int.mcap", studio_mcap(rec, meta={"joint_names": "5"})),
        Case("label_not_json.mcap", studio_mcap(rec, meta={"label": "{not json"})),
        Case("hand_scale_nan.mcap", studio_mcap(rec, meta={"hand_scale": "NaN"})),
        Case("deep_calibration.mcap", studio_mcap(rec, calibration="[" * 50_000 + "]" * 50_000)),
        Case("no_messages.mcap", studio_mcap(rec, bodies=[])),
    ]
    variants = {
        "nan_position": lambda b, k: (
            b.replace(b'"position": ', b'"position": NaN, "x": ', 1) if k == 3 else b
        ),
        "string_position": lambda b, k: _joint_body(k * 0.01, ["a"] * 20) if k == 5 else b,
        "no_joints_key": lambda b, k: b'{"sample_time": 0.5}' if k == 2 else b,
        "not_json": lambda b, k: b"\xff\x00garbage" if k == 1 else b,
        "deep_message": lambda b, k: b"[" * 50_000 + b"]" * 50_000 if k == 0 else b,
        "renamed_joint": lambda b, k: (
            _joint_body(k * 0.01, [0.1] * 20, ["x"] * 20) if k == 7 else b
        ),
        "time_backwards": lambda b, k: _joint_body(0.0, [0.1] * 20) if k == n - 1 else b,
        "time_inf": lambda b, k: _joint_body(float("inf"), [0.1] * 20) if k == 4 else b,
        "too_many_joints": lambda b, k: _joint_body(
            k * 0.01, [0.1] * 5000, [str(i) for i in range(5000)]
        ),
        "too_few_joints": lambda b, k: _joint_body(k * 0.01, [0.1] * 3),
        "huge_position": lambda b, k: b.replace(b'"position": ', b'"position": 1e999, "y": ', 1),
        "body_is_list": lambda b, k: b"[1, 2, 3]" if k == 6 else b,
    }
    for label, change in variants.items():
        changed = [change(body, k) for k, body in enumerate(bodies)]
        cases.append(Case(f"{label}.mcap", studio_mcap(rec, bodies=changed)))
    for k, cut in enumerate(np.linspace(9, len(good) - 1, 30).astype(int)):
        cases.append(Case(f"truncated_{k:02d}_at_{cut}.mcap", good[:cut]))
    rng = np.random.default_rng(7)
    data_end = len(good) - 2048  # the data section: guarded by the checksums
    for k, at in enumerate(np.linspace(8, data_end, 12).astype(int)):
        corrupt = bytearray(good)
        corrupt[at : at + 16] = rng.integers(0, 256, 16, dtype=np.uint8).tobytes()
        if bytes(corrupt) != good:
            cases.append(Case(f"corrupt_{k:02d}_at_{at}.mcap", bytes(corrupt)))
    return cases


def _mat_cases() -> list[Case]:
    def ninapro(**changes) -> bytes:
        variables = ninapro_vars()
        for key, value in changes.items():
            if value is None:
                variables.pop(key)
            else:
                variables[key] = value
        return mat_bytes(variables)

    cell = np.empty((2, 2), object)
    cell[:] = [[np.zeros((3, 22)), "x"], [1, 2]]
    nan_glove = ninapro_vars()["glove"].copy()
    nan_glove[12, 4] = np.nan
    inf_glove = nan_glove.copy()
    inf_glove[12, 4] = np.inf
    good = mat_bytes(ninapro_vars())
    cases = [
        Case("glove_string.mat", ninapro(glove="a string, not an array")),
        Case("glove_complex.mat", ninapro(glove=np.ones((60, 22)) * (1 + 1j))),
        Case("glove_cells.mat", ninapro(glove=cell)),
        Case("glove_struct.mat", ninapro(glove={"a": np.ones(3)})),
        Case("glove_nan.mat", ninapro(glove=nan_glove)),
        Case("glove_inf.mat", ninapro(glove=inf_glove)),
        Case("glove_1d.mat", ninapro(glove=np.ones(60))),
        Case("glove_3d.mat", ninapro(glove=np.ones((60, 22, 2)))),
        Case("glove_empty.mat", ninapro(glove=np.zeros((0, 22)))),
        Case("glove_3_channels.mat", ninapro(glove=np.ones((60, 3)))),
        Case("restimulus_text.mat", ninapro(restimulus="1111")),
        Case("restimulus_negative.mat", ninapro(restimulus=-np.ones((60, 1)))),
        Case("restimulus_fraction.mat", ninapro(restimulus=np.full((60, 1), 0.5))),
        Case("restimulus_short.mat", ninapro(restimulus=np.ones((10, 1)))),
        Case("restimulus_zero.mat", ninapro(restimulus=np.zeros((60, 1)))),
        Case("no_rerepetition.mat", ninapro(rerepetition=None)),
        Case("huge_rows.mat", mat_with_dims(10**9)),
        Case("huge_columns.mat", mat_with_dims(2, 2**30)),
        Case("zlib_bomb.mat", mat_zlib_bomb(512 * MIB, "glove")),
        Case("zlib_bomb_other.mat", mat_zlib_bomb(512 * MIB)),
        Case(
            "hdf5_v73.mat",
            b"MATLAB 7.3 MAT-file".ljust(116, b" ")
            + bytes(8)
            + b"\x00\x02IM"
            + b"\x89HDF\r\n\x1a\n"
            + bytes(64),
        ),
        Case("garbage.mat", bytes(range(256)) * 4),
        Case("text.mat", b"this is not a MATLAB file\n" * 10),
    ]
    for k, cut in enumerate(np.linspace(10, len(good) - 1, 15).astype(int)):
        cases.append(Case(f"truncated_{k:02d}_at_{cut}.mat", good[:cut]))
    return cases


def _csv_cases() -> list[Case]:
    rows = _good_csv_rows()
    return [
        Case("nan_row.csv", _csv(rows[:10] + ["0.10,nan,1,2"] + rows[11:])),
        Case("inf_row.csv", _csv(rows[:10] + ["0.10,inf,1,2"] + rows[11:])),
        Case("text_cell.csv", _csv(rows[:10] + ["0.10,abc,1,2"] + rows[11:])),
        Case("time_back.csv", _csv(rows + ["0.00,1,2,3"])),
        Case("header_only.csv", _csv([])),
        Case("one_row.csv", _csv(rows[:1])),
        Case(
            "missing_column.csv",
            b"time,a,b\n" + b"\n".join(r.rsplit(",", 1)[0].encode() for r in rows),
        ),
        Case("binary.csv", bytes(range(256)) * 8),
        Case("empty.csv", b""),
        Case("ragged.csv", _csv(rows[:5] + ["0.05,1"] + rows[6:])),
    ]


def _map_cases() -> list[Case]:
    good = json.dumps(CSV_MAP)
    return [
        Case("deep_50000.json", deep_json(50_000), "map"),
        Case("wide_144000.json", wide_map(144_000), "map"),
        Case("wide_600.json", wide_map(600), "map"),
        Case(
            "two_mib.json",
            good[:-1].encode() + b', "description": "' + b"x" * (2 * MIB) + b'"}',
            "map",
        ),
        Case("nan_gain.json", good.replace('"gain": 0.5', '"gain": NaN', 1).encode(), "map"),
        Case("not_json.json", b"{nope", "map"),
        Case("unknown_joint.json", good.replace("index_mcp", "sixth_finger").encode(), "map"),
        Case("top_level_list.json", b"[1, 2, 3]", "map"),
        Case("no_time.json", json.dumps({**CSV_MAP, "time": None}).encode(), "map"),
        Case("latin1.json", b"\xff\xfe{}", "map"),
        Case("gain_text.json", good.replace('"gain": 0.5', '"gain": "big"', 1).encode(), "map"),
    ]


OVER_THE_LIMIT = ("zstd_bomb_1GiB.mcap", "declares_2_63.mcap", "zlib_bomb.mat", "huge_rows.mat")
"""Cases whose headers declare more than the limits: refused at once, however loaded the
machine (the others inflate up to what they declare, within the limits, before failing)."""

HOSTILE = [
    "../../../etc/passwd.mcap",
    "a\nb.mcap",
    "x" * 200 + ".mcap",
    "CON.mcap",
    ".hidden.mcap",
    "ünï cødé.mcap",
    "$(rm -rf ~).mcap",
    "name; drop table.mcap",
    "..mcap",
    "-rf.mcap",
]


def corpus(tmp: Path) -> list[Case]:
    """Every case, generated: about 140 files and maps."""
    rec = _recording()
    good = write_recording(tmp / "good.mcap", rec, frames_fn=None).read_bytes()
    (tmp / "good.mcap").unlink()
    cases = _mcap_cases(good, rec) + _mat_cases() + _csv_cases() + _map_cases()
    cases += [Case(name, good[: len(good) // 2]) for name in HOSTILE]
    return cases


@pytest.fixture(scope="module")
def cases(tmp_path_factory) -> list[Case]:
    return corpus(tmp_path_factory.mktemp("corpus-src"))


@pytest.fixture(scope="module")
def dataset(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("dataset")
    for path in sorted(DEMO.glob("cylinder__op1__0[0-2].mcap")) + sorted(
        DEMO.glob("big_ball__op1__0[0-2].mcap")
    ):
        shutil.copy(path, folder / path.name)
    return folder


def snapshot(folder: Path) -> dict[str, tuple[int, int]]:
    """Every entry of a folder (hidden ones too) with its size and modification time."""
    return {
        str(p.relative_to(folder)): (p.stat().st_size, p.stat().st_mtime_ns)
        for p in sorted(folder.rglob("*"))
    }


def test_corpus_is_large_and_varied(cases):
    assert len(cases) >= 100
    kinds = {c.name.rsplit(".", 1)[-1] for c in cases}
    assert kinds == {"mcap", "mat", "csv", "json"}
    assert len({c.name for c in cases}) == len(cases)


def _disk_name(name: str) -> str:
    return name.replace("/", "_")


def _write_case(folder: Path, case: Case) -> tuple[Path, list[str]]:
    """The case on disk and the extra CLI arguments it needs (a map for CSV)."""
    folder.mkdir(parents=True, exist_ok=True)
    if case.kind == "map":
        (folder / "good.csv").write_bytes(_csv(_good_csv_rows()))
        path = folder / case.name
        path.write_bytes(case.data)
        return folder / "good.csv", ["--map", str(path), "--format", "csv"]
    path = folder / _disk_name(case.name)
    path.write_bytes(case.data)
    if path.suffix == ".csv":
        (folder / "map.json").write_text(json.dumps(CSV_MAP))
        return path, ["--map", str(folder / "map.json"), "--format", "csv"]
    return path, []


def test_cli_refuses_every_case_with_exit_2_naming_the_file(cases, dataset, tmp_path, capsys):
    from studio import ModelSpec, Workspace

    lib = tmp_path / "lib.json"
    ws = Workspace.open(dataset)
    ws.fit_all(ModelSpec(n_clusters=4))
    ws.library.save(lib)
    before = snapshot(dataset)
    start = time.perf_counter()
    for k, case in enumerate(cases):
        path, extra = _write_case(tmp_path / f"c{k}", case)
        named = Path(extra[1]).name if case.kind == "map" else path.name
        out = tmp_path / f"out{k}"
        code = main(["import", str(path), "--out", str(out), *extra])
        text = "".join(capsys.readouterr())
        assert code == 2, f"import {case.name}: exit {code}\n{text}"
        assert named in text and "Traceback" not in text, f"import {case.name}: {text}"
        assert not out.exists() or not any(out.glob("*.mcap")), case.name
        if case.kind == "map":
            continue
        for argv in (["info", str(path)], ["classify", str(path), "--models", str(lib)]):
            code = main(argv)
            text = "".join(capsys.readouterr())
            assert code == 2, f"{argv[0]} {case.name}: exit {code}\n{text}"
            assert path.name in text, f"{argv[0]} {case.name}: {text}"
    assert snapshot(dataset) == before
    assert time.perf_counter() - start < 30


def test_seven_bad_files_in_one_import_print_one_line_each(cases, tmp_path):
    picks = [c for c in cases if c.kind == "file" and not c.name.endswith(".csv")][::12][:7]
    paths = [_write_case(tmp_path / "in", c)[0] for c in picks]
    run = subprocess.run(
        [sys.executable, "-m", "studio", "import", *map(str, paths), "--out", str(tmp_path / "o")],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert run.returncode == 2, run.stdout + run.stderr
    assert "Traceback" not in run.stdout + run.stderr
    failed = [line for line in run.stdout.splitlines() if line.startswith("failed: ")]
    assert len(failed) == 7
    for path in paths:
        assert sum(path.name in line for line in failed) >= 1, path.name


def _post(client, route: str, case: Case):
    if case.kind == "map":
        files = {"file": ("good.csv", _csv(_good_csv_rows())), "map_file": (case.name, case.data)}
        return client.post(route, files=files, data={"format": "csv"})
    files = {"file": (case.name, case.data)}
    if case.name.endswith(".csv"):
        files["map_file"] = ("map.json", json.dumps(CSV_MAP).encode())
    return client.post(route, files=files)


def _upload_name(name: str) -> str:
    return safe_name(name.replace("\\", "/").rsplit("/", 1)[-1], "upload")


def test_rest_api_refuses_every_case_with_a_4xx_naming_the_file(cases, dataset, tmp_path):
    from studio.server import create_app

    folder = tmp_path / "data"
    shutil.copytree(dataset, folder)
    before = snapshot(folder)
    rss_before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss  # KiB on Linux
    start = time.perf_counter()
    with TestClient(create_app(folder)) as client:
        for case in cases:
            routes = (
                ["/api/recordings"] if case.kind == "map" else ["/api/recordings", "/api/classify"]
            )
            for route in routes:
                sent = time.perf_counter()
                r = _post(client, route, case)
                if case.name in OVER_THE_LIMIT:  # refused before it is inflated
                    assert time.perf_counter() - sent < 1.0, f"{route} {case.name}"
                assert 400 <= r.status_code < 500, f"{route} {case.name}: {r.status_code} {r.text}"
                message = r.json()["error"]
                if case.name in HOSTILE:  # the client's encoding of the name varies
                    named = message.split(": ", 1)[0]
                    assert re.fullmatch(r"[A-Za-z0-9_-][A-Za-z0-9._-]*", named), message
                else:
                    assert _upload_name(case.name) in message, f"{route} {case.name}: {message}"
                assert str(folder) not in message and "/tmp" not in message, message
        assert len(client.get("/api/recordings").json()["recordings"]) == 6
    assert snapshot(folder) == before  # nothing added, nothing left over
    grown_mib = (resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - rss_before) / 1024
    assert grown_mib < 300, f"the server's memory grew by {grown_mib:.0f} MiB"
    assert time.perf_counter() - start < 30


def test_bombs_never_take_the_memory_they_claim(cases, dataset, tmp_path):
    """Peak Python allocations (tracemalloc: every thread, the server's included) while each
    bomb is uploaded: far below what the bombs expand to (512 MiB to 8 EiB)."""
    import tracemalloc

    from studio.server import create_app

    bombs = [c for c in cases if "bomb" in c.name or "liar" in c.name or c.name in OVER_THE_LIMIT]
    assert len(bombs) >= 8
    folder = tmp_path / "data"
    shutil.copytree(dataset, folder)
    with TestClient(create_app(folder)) as client:
        for case in bombs:
            tracemalloc.start()
            try:
                r = _post(client, "/api/recordings", case)
                _, peak = tracemalloc.get_traced_memory()
            finally:
                tracemalloc.stop()
            assert r.status_code == 400, (case.name, r.text)
            assert peak < 100 * MIB, f"{case.name}: peak {peak / MIB:.0f} MiB"
