"""No silent duplicates: import, upload and evaluation detect the same content stored twice."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from fastapi.testclient import TestClient

from studio.cli.main import main
from studio.recognition.baselines import DTWNearestNeighbour, cross_validate
from studio.recognition.splits import LeakError, check_disjoint, make_splits
from studio.recordings.dataset import load_dataset
from studio.recordings.duplicates import DuplicateError, find_duplicates, split_new
from studio.recordings.mcap_io import read_recording, write_recording
from studio.server import create_app

REPO = Path(__file__).resolve().parents[1]
DEMO = REPO / "sessions" / "demo"
FILES = ("cylinder__op1__00", "cylinder__op2__00", "hammer__op1__00", "hammer__op2__00")


@pytest.fixture
def src(tmp_path) -> Path:
    """A folder of four demo recordings (copies; sessions/demo is never written)."""
    folder = tmp_path / "src"
    folder.mkdir()
    for name in FILES:
        shutil.copy(DEMO / f"{name}.mcap", folder / f"{name}.mcap")
    return folder


def names(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir())


def relabelled_copy(path: Path, dest: Path) -> Path:
    """The recording of ``path`` with another label, subject, index and source."""
    rec = read_recording(path)
    copy = rec.replace(label="pinch", subject="zoe", demo_index=7, source="renamed.csv")
    return write_recording(dest, copy)


# ---------------------------------------------------------------- building blocks
def test_find_duplicates_against_the_dataset_and_within_the_batch(src):
    a, b, c = (read_recording(src / f"{n}.mcap") for n in FILES[:3])
    renamed = a.replace(label="other", subject="x", demo_index=9, source="elsewhere")
    assert renamed.content_hash == a.content_hash  # metadata does not count
    dups = find_duplicates([b, renamed, c, c], {"old_a": a}, ["b", "renamed", "c1", "c2"])
    assert [(d.index, d.existing, d.in_batch) for d in dups] == [
        (1, "old_a", False),
        (3, "c1", True),
    ]
    kept, _ = split_new([b, renamed, c, c], {"old_a": a})
    assert kept == [b, c]
    assert issubclass(LeakError, DuplicateError)


# ---------------------------------------------------------------- studio import
def test_importing_the_same_folder_twice_imports_nothing_twice(src, tmp_path, capsys):
    out = tmp_path / "ds"
    assert main(["import", str(src), "--out", str(out)]) == 0
    assert "imported 4 recording(s)" in capsys.readouterr().out
    before = names(out)
    assert len(before) == 4

    code = main(["import", str(src), "--out", str(out)])
    text = capsys.readouterr().out
    assert code == 0  # skipped duplicates are not failures
    assert "imported 0 recording(s)" in text
    assert "skipped 4 recording(s) already in the dataset" in text
    for name in FILES:  # each skipped file is listed with the existing recording
        assert f"{src / name}.mcap" in text
        assert f"has the same content as {name} already in the dataset" in text
    assert names(out) == before

    assert main(["import", str(src), "--out", str(out), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["imported"] == 0 and doc["files"] == [] and doc["errors"] == {}
    rows = doc["skipped_duplicates"]
    assert [(Path(r["recording"]).stem, r["existing"], r["in_batch"]) for r in rows] == [
        (name, name, False) for name in FILES
    ]
    assert names(out) == before


def test_a_renamed_copy_is_caught_and_allow_duplicates_keeps_it(src, tmp_path, capsys):
    out = tmp_path / "ds"
    assert main(["import", str(src), "--out", str(out)]) == 0
    capsys.readouterr()
    copy = relabelled_copy(src / "hammer__op2__00.mcap", tmp_path / "my_pinch.mcap")

    assert main(["import", str(copy), "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "imported 0 recording(s)" in text
    assert str(copy) in text and "pinch/zoe/#7" in text
    assert "same content as hammer__op2__00 already in the dataset" in text
    assert len(names(out)) == 4

    assert main(["import", str(copy), "--out", str(out), "--allow-duplicates"]) == 0
    assert "imported 1 recording(s)" in capsys.readouterr().out
    recs = load_dataset(out).recordings
    assert len(recs) == 5 and recs["pinch__zoe__07"].label == "pinch"


def test_a_repeat_within_one_import_is_imported_once_and_the_rest_still_is(src, tmp_path, capsys):
    relabelled_copy(src / "cylinder__op1__00.mcap", src / "zz_copy.mcap")
    (src / "broken.mcap").write_bytes(b"not an mcap file")
    out = tmp_path / "ds"
    code = main(["import", str(src), "--out", str(out), "--json"])
    doc = json.loads(capsys.readouterr().out)
    assert code == 1  # the broken file: partly failed, as before
    assert doc["imported"] == 4 and list(doc["errors"]) == [str(src / "broken.mcap")]
    (row,) = doc["skipped_duplicates"]
    assert row["recording"] == str(src / "zz_copy.mcap") and row["in_batch"]
    assert row["existing"].startswith(str(src / "cylinder__op1__00.mcap"))
    assert (row["label"], row["subject"], row["demo_index"]) == ("pinch", "zoe", 7)
    assert len(load_dataset(out).recordings) == 4


# ---------------------------------------------------------------- REST upload
@pytest.fixture
def client(src):
    with TestClient(create_app(src, max_upload_bytes=2 * 2**20)) as c:
        c.data_dir = src
        yield c


def test_uploading_an_existing_recording_answers_with_it(client):
    before = names(client.data_dir)
    mcap = (client.data_dir / "hammer__op1__00.mcap").read_bytes()
    for _ in range(2):
        r = client.post("/api/recordings", files={"file": ("again.mcap", mcap)})
        assert r.status_code == 200, r.text
        body = r.json()
        assert body["added"] == [] and [e["id"] for e in body["existing"]] == ["hammer__op1__00"]
    assert names(client.data_dir) == before
    assert len(client.get("/api/recordings").json()["recordings"]) == len(FILES)

    r = client.post(
        "/api/recordings",
        files={"file": ("again.mcap", mcap)},
        data={"allow_duplicates": "true"},
    )
    assert r.status_code == 201, r.text
    assert [a["id"] for a in r.json()["added"]] == ["hammer__op1__00-2"]
    assert r.json()["existing"] == []


def test_a_new_upload_is_added_once_then_answered_with_its_id(client, tmp_path):
    rec = read_recording(client.data_dir / "cylinder__op1__00.mcap")
    fresh = rec.replace(q=rec.q + 0.01, subject="op9", source="fresh")
    data = write_recording(tmp_path / "fresh.mcap", fresh).read_bytes()
    r = client.post("/api/recordings", files={"file": ("fresh.mcap", data)})
    assert r.status_code == 201, r.text
    (added,) = r.json()["added"]
    assert added["id"] == "cylinder__op9__00" and r.json()["existing"] == []
    # the same content under another name and label is the same recording
    renamed = write_recording(tmp_path / "renamed.mcap", fresh.replace(label="pinch")).read_bytes()
    r = client.post("/api/recordings", files={"file": ("renamed.mcap", renamed)})
    assert r.status_code == 200, r.text
    assert r.json()["added"] == []
    assert [e["id"] for e in r.json()["existing"]] == ["cylinder__op9__00"]
    assert len(client.get("/api/recordings").json()["recordings"]) == len(FILES) + 1


# ---------------------------------------------------------------- evaluation
@pytest.fixture
def leaky(src, tmp_path):
    """The four recordings and a relabelled copy of one of them (by another subject)."""
    relabelled_copy(src / "hammer__op2__00.mcap", src / "pinch__zoe__07.mcap")
    return src


def test_evaluate_refuses_a_split_with_the_same_content_on_both_sides(leaky, capsys):
    code = main(["evaluate", str(leaky), "--baselines", "none"])
    err = capsys.readouterr().err
    assert code == 2
    assert "same content" in err
    assert "hammer/op2/#0" in err and "pinch/zoe/#7" in err and "renamed.csv" in err


def test_check_disjoint_names_the_pair_and_passes_a_clean_split(leaky):
    recs = list(load_dataset(leaky).recordings.values())
    labels, subjects = [r.label for r in recs], [r.subject for r in recs]
    splits = make_splits(labels, subjects, "loo")
    with pytest.raises(LeakError, match=r"hammer/op2/#0.*pinch/zoe/#7|pinch/zoe/#7.*hammer/op2/#0"):
        check_disjoint(recs, splits)
    ids = list(load_dataset(leaky).recordings)
    with pytest.raises(LeakError, match="pinch__zoe__07"):
        check_disjoint(recs, splits, ids)
    # both copies on the same side of every split: nothing leaks
    same_side = [r.replace(subject="op2") if r.subject == "zoe" else r for r in recs]
    check_disjoint(same_side, make_splits(labels, [r.subject for r in same_side], "loso"))
    with pytest.raises(LeakError, match="pinch/zoe/#7"):
        cross_validate(DTWNearestNeighbour(), recs)
    clean = [r for r in recs if r.label != "pinch"]
    assert np.isfinite(cross_validate(DTWNearestNeighbour(), clean).accuracy)
