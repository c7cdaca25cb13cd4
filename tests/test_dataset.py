import json

import pytest

from studio.cli.main import main
from studio.errors import FormatError
from studio.recordings.dataset import load_dataset, safe_name, save_recordings, summarize
from studio.recordings.mcap_io import write_recording


def test_save_and_load_dataset(tmp_path, make_recording):
    recs = [
        make_recording(seed=i, label=lbl, subject=s, demo_index=i)
        for i, (lbl, s) in enumerate([("cylinder", "op1"), ("cylinder", "op2"), ("hammer", "op1")])
    ]
    paths = save_recordings(tmp_path / "ds", recs)
    assert [p.name for p in paths] == [
        "cylinder__op1__00.mcap",
        "cylinder__op2__01.mcap",
        "hammer__op1__02.mcap",
    ]
    report = load_dataset(tmp_path / "ds")
    assert len(report.recordings) == 3 and not report.errors
    s = summarize(report.recordings)
    assert s["labels"]["cylinder"]["recordings"] == 2
    assert s["labels"]["cylinder"]["subjects"] == {"op1": 1, "op2": 1}
    assert s["subjects"] == {"op1": 2, "op2": 1}


def test_name_collisions_never_overwrite(tmp_path, make_recording):
    a, b = make_recording(seed=1), make_recording(seed=2)  # same label/subject/index
    p1 = save_recordings(tmp_path, [a])
    p2 = save_recordings(tmp_path, [b])
    assert p1[0].name == "cylinder__op1__02.mcap" and p2[0].name == "cylinder__op1__02-2.mcap"
    loaded = load_dataset(tmp_path).recordings
    assert loaded["cylinder__op1__02"].same_as(a) and loaded["cylinder__op1__02-2"].same_as(b)


def test_unsafe_names_are_sanitised():
    assert safe_name("../../etc/passwd") == "etc_passwd"
    assert safe_name("big bottle/ü") == "big_bottle"
    assert safe_name("...") == "x"


def test_bad_file_is_reported_and_good_ones_load(tmp_path, make_recording):
    write_recording(tmp_path / "good.mcap", make_recording())
    (tmp_path / "bad.mcap").write_bytes(b"garbage")
    with pytest.raises(FormatError, match="bad.mcap"):
        load_dataset(tmp_path)
    report = load_dataset(tmp_path, strict=False)
    assert list(report.recordings) == ["good"] and "bad.mcap" in next(iter(report.errors))


def test_not_a_folder(tmp_path):
    with pytest.raises(FormatError, match="not a dataset folder"):
        load_dataset(tmp_path / "missing")
    with pytest.raises(FormatError, match="holds no .mcap"):
        load_dataset(tmp_path)


def test_info_cli_json(tmp_path, make_recording, capsys):
    save_recordings(
        tmp_path, [make_recording(seed=i, demo_index=i, subject=f"op{i % 2}") for i in range(4)]
    )
    assert main(["info", str(tmp_path), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["recordings"] == 4 and doc["labels"]["cylinder"]["subjects"] == {"op0": 2, "op1": 2}
    assert main(["info", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "cylinder" in out and "op0" in out


def test_info_cli_error_exit_code(tmp_path, capsys):
    assert main(["info", str(tmp_path / "nope")]) == 2
    assert "not a dataset folder" in capsys.readouterr().err
