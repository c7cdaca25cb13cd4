"""Read limits (decompression bombs, huge dimensions), sensor-map limits, batch staging.

Each test can fail: a reader that inflated a bomb before checking would take seconds and
a GiB (the timings are asserted), a map checked recursively would raise RecursionError,
a batch moved file by file would show part of itself.
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import tracemalloc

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
    ninapro_vars,
    wide_map,
    zstd_bomb,
)

from studio.cli.main import main
from studio.errors import FormatError, LimitError, SensorMapError
from studio.gloves.sensor_map import MAX_CHANNELS, MAX_DEPTH, MAX_MAP_BYTES, SensorMap
from studio.recordings.dataset import load_dataset, save_recordings
from studio.recordings.limits import ReadLimits, use_limits
from studio.recordings.mat_guard import check_mat
from studio.recordings.mcap_io import read_recording, write_recording
from studio.recordings.ninapro import import_ninapro
from studio.recordings.staging import (
    FILES_DIR,
    MANIFEST,
    clean_leftovers,
    commit_batch,
    new_staging,
    pending_names,
)


@contextlib.contextmanager
def allocation_peak():
    """Python's peak allocation [bytes] inside the block (tracemalloc): a refusal that reads
    only a header stays far below what the file claims to inflate to, on any machine."""
    tracemalloc.start()
    peaks: list[int] = []
    try:
        yield lambda: peaks[0]
    finally:
        peaks.append(tracemalloc.get_traced_memory()[1])
        tracemalloc.stop()


# ------------------------------------------------------------------ MCAP


def test_zstd_bomb_is_refused_before_it_is_inflated(tmp_path):
    path = tmp_path / "bomb.mcap"
    path.write_bytes(zstd_bomb(GIB))
    assert path.stat().st_size < 64 * 1024
    with allocation_peak() as peak:
        with pytest.raises(LimitError, match=r"bomb\.mcap: its chunks decompress to 1073741824"):
            read_recording(path)
    assert peak() < 16 * MIB  # refused before inflating


def test_a_chunk_that_lies_about_its_size_is_cut_off(tmp_path):
    path = tmp_path / "liar.mcap"
    path.write_bytes(zstd_bomb(64 * MIB, declared=1000))
    with allocation_peak() as peak:
        with pytest.raises(FormatError, match=r"liar\.mcap: a chunk declares 1000 bytes"):
            read_recording(path)
    assert peak() < 16 * MIB  # refused before inflating


def test_lz4_bomb_within_the_limit_is_refused_without_a_record_loop(tmp_path):
    path = tmp_path / "lz4.mcap"
    path.write_bytes(lz4_bomb(256 * MIB))
    with allocation_peak() as peak:
        with pytest.raises(FormatError, match=r"lz4\.mcap: a chunk holds a record of kind 0x00"):
            read_recording(path)
    assert peak() < 2.2 * 256 * MIB  # the inflated chunk and one copy, nothing per record


def test_samples_limit_names_the_file_and_is_raised_by_the_option(tmp_path, make_recording):
    path = write_recording(tmp_path / "r.mcap", make_recording(n=50), frames_fn=None)
    with pytest.raises(LimitError, match=r"r\.mcap: 11 samples, over the limit of 10"):
        read_recording(path, ReadLimits(max_samples=10))
    with use_limits(ReadLimits(max_samples=10)), pytest.raises(LimitError):
        read_recording(path)
    assert read_recording(path, ReadLimits(max_samples=50)).n_samples == 50


def test_cli_limit_options_refuse_and_raise(tmp_path, make_recording, capsys):
    path = write_recording(tmp_path / "r.mcap", make_recording(n=50), frames_fn=None)
    assert main(["info", str(path), "--max-samples", "10"]) == 2
    err = capsys.readouterr().err
    assert "r.mcap: 11 samples, over the limit of 10" in err and "--max-samples" in err
    assert main(["info", str(path), "--max-samples", "50"]) == 0
    bomb = tmp_path / "bomb.mcap"
    bomb.write_bytes(zstd_bomb(GIB))
    assert main(["info", str(bomb)]) == 2
    assert "over the limit of 335544320 bytes" in capsys.readouterr().err
    assert main(["info", str(bomb), "--max-uncompressed-mb", "0"]) == 2
    assert "--max-uncompressed-mb must be > 0" in capsys.readouterr().err


def test_server_limits_follow_the_upload_limit():
    limits = ReadLimits.for_upload(2 * MIB)
    assert limits.max_uncompressed_bytes == 32 * MIB
    with pytest.raises(LimitError, match="max-upload-mb"):
        limits.check_bytes("x.mcap", 33 * MIB)


# ------------------------------------------------------------------ .mat


def test_mat_huge_dimensions_in_a_lying_header_are_refused(tmp_path):
    path = tmp_path / "dims.mat"
    path.write_bytes(mat_with_dims(10**9))
    with allocation_peak() as peak:
        with pytest.raises(LimitError, match=r"dims\.mat: variable 'glove' \(1000000000, 22\)"):
            import_ninapro(path)
    assert peak() < 16 * MIB  # refused before inflating


def test_mat_compressed_bomb_is_refused_from_its_header(tmp_path):
    path = tmp_path / "bomb.mat"
    path.write_bytes(mat_zlib_bomb(256 * MIB))
    assert path.stat().st_size < 2 * MIB
    with allocation_peak() as peak:
        with pytest.raises(LimitError, match=r"bomb\.mat: variable 'x' \(1, 268435456\)"):
            check_mat(path, ReadLimits())
    assert peak() < 16 * MIB  # refused before inflating


def test_mat_cell_array_is_bounded_by_what_it_inflates_to(tmp_path):
    cell = np.empty((1, 1), object)
    cell[0, 0] = np.zeros((500_000, 3))  # 12 MB inside a 1 x 1 cell
    path = tmp_path / "cells.mat"
    path.write_bytes(mat_bytes({"X": cell}))
    with pytest.raises(LimitError, match=r"cells\.mat: its compressed variables inflate"):
        check_mat(path, ReadLimits(max_uncompressed_bytes=4 * MIB))
    check_mat(path, ReadLimits())  # within the default


def test_mat_declared_bytes_over_the_limit(tmp_path):
    path = tmp_path / "wide.mat"
    path.write_bytes(mat_bytes({"glove": np.zeros((1000, 2000))}))  # 16 MB, 1000 rows
    with pytest.raises(LimitError, match=r"variable 'glove' \(1000, 2000\): declares 16000000"):
        check_mat(path, ReadLimits(max_uncompressed_bytes=8 * MIB))


@pytest.mark.parametrize(
    ("glove", "message"),
    [
        ("hello", "'glove' must be a numeric array, got a string"),
        (np.array([[1 + 2j, 3]]), "'glove' must be a numeric array, got complex"),
        (np.zeros((0, 22)), "'glove' must be an \\(n, channels\\) array"),
    ],
)
def test_ninapro_wrong_types_are_format_errors(tmp_path, glove, message):
    variables = ninapro_vars()
    variables["glove"] = glove
    path = tmp_path / "bad.mat"
    path.write_bytes(mat_bytes(variables))
    with pytest.raises(FormatError, match=r"bad\.mat: " + message):
        import_ninapro(path)


# ------------------------------------------------------------------ sensor maps


def _map_file(tmp_path, data: bytes):
    path = tmp_path / "map.json"
    path.write_bytes(data)
    return path


def test_deep_sensor_map_is_refused_before_parsing(tmp_path, monkeypatch):
    import studio.gloves.sensor_map as sensor_map_module

    def no_parse(*args, **kwargs):
        raise AssertionError("a too deep map reached the JSON parser")

    path = _map_file(tmp_path, deep_json(50_000))
    monkeypatch.setattr(sensor_map_module.json, "loads", no_parse)
    with pytest.raises(
        SensorMapError, match=f"nested 50002 levels deep, over the limit of {MAX_DEPTH}"
    ):
        SensorMap.from_file(path)
    monkeypatch.undo()
    SensorMap.from_file(_map_file(tmp_path, deep_json(3)))  # a little nesting is fine


def test_huge_and_wide_sensor_maps_are_refused_before_parsing(tmp_path, monkeypatch):
    """The size and channel-count limits act before the work they bound: an over-size file
    never reaches the JSON parser and an over-wide map builds no channel."""
    import studio.gloves.sensor_map as sensor_map_module

    parsed: list[int] = []
    built: list[int] = []
    real_loads, real_channel = json.loads, sensor_map_module.Channel

    def counting_loads(text, **kwargs):
        parsed.append(len(text))
        return real_loads(text, **kwargs)

    def counting_channel(*args, **kwargs):
        built.append(1)
        return real_channel(*args, **kwargs)

    monkeypatch.setattr(sensor_map_module.json, "loads", counting_loads)
    monkeypatch.setattr(sensor_map_module, "Channel", counting_channel)
    with pytest.raises(SensorMapError, match=f"over the limit of {MAX_MAP_BYTES} bytes"):
        SensorMap.from_file(_map_file(tmp_path, wide_map(144_000)))
    assert parsed == []
    with pytest.raises(SensorMapError, match=f"{MAX_CHANNELS + 1} channels, over the limit"):
        SensorMap.from_file(_map_file(tmp_path, wide_map(MAX_CHANNELS + 1)))
    doc = real_loads(wide_map(144_000))
    with pytest.raises(SensorMapError, match="144000 channels, over the limit"):
        SensorMap.from_dict(doc)
    assert built == []
    assert len(SensorMap.from_file(_map_file(tmp_path, wide_map(30))).channels) == 30
    assert len(built) == 30


def test_sensor_map_nan_and_non_utf8_are_refused(tmp_path):
    doc = b'{"name": "n", "time": {"sample_rate": 100}, "channels": [{"column": 0, "gain": NaN}]}'
    with pytest.raises(SensorMapError, match="NaN is not a number a sensor map may hold"):
        SensorMap.from_file(_map_file(tmp_path, doc))
    with pytest.raises(SensorMapError, match="not valid JSON"):
        SensorMap.from_file(_map_file(tmp_path, b"\xff\xfe{"))


# ------------------------------------------------------------------ staging


def _stage(folder, recs):
    staging = new_staging(folder)
    names = [f"r{k}.mcap" for k in range(len(recs))]
    for name, rec in zip(names, recs, strict=True):
        write_recording(staging / FILES_DIR / name, rec, frames_fn=None)
    return staging, names


def test_commit_batch_moves_all(tmp_path, make_recording):
    staging, names = _stage(tmp_path, [make_recording(seed=k) for k in range(3)])
    commit_batch(staging, tmp_path, names)
    assert sorted(p.name for p in tmp_path.glob("*.mcap")) == names
    assert not (staging / MANIFEST).exists()


def test_uncommitted_staging_is_removed_at_start_up(tmp_path, make_recording):
    write_recording(tmp_path / "kept.mcap", make_recording(seed=9), frames_fn=None)
    staging, _ = _stage(tmp_path, [make_recording(seed=k) for k in range(3)])
    (tmp_path / ".kept.mcap.abc123.tmp").write_bytes(b"half")
    done = clean_leftovers(tmp_path)
    assert len(done) == 2 and "not committed" in done[0] and "temporary file" in done[1]
    assert sorted(os.listdir(tmp_path)) == ["kept.mcap"]


def test_committed_batch_cut_mid_move_is_hidden_then_completed(tmp_path, make_recording):
    write_recording(tmp_path / "kept.mcap", make_recording(seed=9), frames_fn=None)
    staging, names = _stage(tmp_path, [make_recording(seed=k) for k in range(4)])
    (staging / MANIFEST).write_text(json.dumps({"files": names, "dir": FILES_DIR}))
    os.replace(staging / FILES_DIR / names[0], tmp_path / names[0])  # a crash after one move
    assert pending_names(tmp_path) == set(names)
    assert list(load_dataset(tmp_path).recordings) == ["kept"]  # never part of a batch
    done = clean_leftovers(tmp_path)
    assert done == [f"completed batch {staging.name}: moved 3 file(s) into {tmp_path}"]
    assert sorted(load_dataset(tmp_path).recordings) == ["kept", "r0", "r1", "r2", "r3"]
    assert sorted(os.listdir(tmp_path)) == sorted(["kept.mcap", *names])


def test_a_manifest_never_moves_files_out_of_the_dataset(tmp_path):
    staging = new_staging(tmp_path)
    (staging / MANIFEST).write_text(json.dumps({"files": ["../../evil.mcap"]}))
    assert pending_names(tmp_path) == set()
    assert "not committed" in clean_leftovers(tmp_path)[0]
    assert os.listdir(tmp_path) == []


def test_save_recordings_is_one_batch(tmp_path, make_recording):
    recs = [make_recording(seed=k, demo_index=k) for k in range(3)]
    written = save_recordings(tmp_path, recs)
    assert [p.name for p in written] == [f"cylinder__op1__{k:02d}.mcap" for k in range(3)]
    assert sorted(os.listdir(tmp_path)) == [p.name for p in written]  # no staging left


def test_csv_rows_and_size_are_bounded(tmp_path, capsys):
    rows = "\n".join(f"{k * 0.01:.2f},{k}" for k in range(30))
    path = tmp_path / "long.csv"
    path.write_text("time,a\n" + rows + "\n")
    glove = {"name": "one", "time": {"column": "time"}, "channels": [{"column": "a"}]}
    (tmp_path / "m.json").write_text(json.dumps(glove))
    argv = ["import", str(path), "--map", str(tmp_path / "m.json"), "--out", str(tmp_path / "o")]
    assert main([*argv, "--max-samples", "20"]) == 2
    assert "long.csv: 30 samples, over the limit of 20" in capsys.readouterr().out
    assert main([*argv, "--max-uncompressed-mb", "0.0001"]) == 2
    assert re.search(
        r"long\.csv: is \d+ bytes .* over the limit of 104 bytes", capsys.readouterr().out
    )
    assert main(argv) == 0
