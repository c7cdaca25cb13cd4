"""`studio import` end to end: a folder of folders with a bad file, a sensor map, --json."""

import json

import numpy as np

from studio.cli.main import main
from studio.recordings.dataset import load_dataset

MAP = {
    "name": "two-sensor",
    "time": {"column": "time", "unit": "s"},
    "channels": [
        {"column": "mcp", "joint": "index_mcp", "gain": 0.5, "offset": -10, "unit": "deg"},
        {"column": "pip", "joint": "index_pip", "gain": 0.5, "offset": -10, "unit": "deg"},
    ],
}


def write_csv(path, n=20, bad_row=None, start=20):
    t = np.arange(n) / 50.0
    lines = ["time,mcp,pip"] + [f"{t[i]:.4f},{start + i},{30 + i}" for i in range(n)]
    if bad_row is not None:
        lines[bad_row + 1] = f"{t[bad_row]:.4f},nan,1"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines) + "\n")


def test_import_tree_reports_bad_files_and_keeps_good_ones(tmp_path, capsys):
    src = tmp_path / "gloves"
    write_csv(src / "cylinder" / "a.csv")
    write_csv(src / "cylinder" / "b.csv", bad_row=5)
    write_csv(src / "hammer" / "c.csv", start=25)  # other content: not a duplicate of a.csv
    (tmp_path / "map.json").write_text(json.dumps(MAP))
    out = tmp_path / "sessions" / "mine"
    code = main(
        [
            "import",
            str(src),
            "--map",
            str(tmp_path / "map.json"),
            "--out",
            str(out),
            "--subject",
            "anna",
            "--json",
        ]
    )
    doc = json.loads(capsys.readouterr().out)
    assert code == 1  # partly failed
    assert doc["imported"] == 2
    ((bad, msg),) = doc["errors"].items()
    assert bad.endswith("b.csv") and "NaN" in msg and "mcp" in msg
    recs = load_dataset(out).recordings
    assert sorted(r.label for r in recs.values()) == ["cylinder", "hammer"]
    rec = next(r for r in recs.values() if r.label == "cylinder")
    assert rec.subject == "anna"
    np.testing.assert_allclose(
        np.degrees(rec.joint_angles(["index_mcp"])[:, 0]), 0.5 * np.arange(20, 40) - 10
    )
    assert not [p for p in out.iterdir() if not p.name.endswith(".mcap")]


def test_import_unknown_format_is_a_clear_error(tmp_path, capsys):
    f = tmp_path / "x.csv"
    write_csv(f)
    assert main(["import", str(f), "--format", "excel", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr()
    assert "excel" in (err.out + err.err) and "csv" in (err.out + err.err)
    assert not (tmp_path / "o").exists()


def test_import_unknown_map_lists_shipped_maps(tmp_path, capsys):
    f = tmp_path / "x.csv"
    write_csv(f)
    assert main(["import", str(f), "--map", "nonexistent_glove", "--out", str(tmp_path / "o")]) == 2
    assert "cyberglove18" in capsys.readouterr().err
