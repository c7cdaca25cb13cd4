"""The committed demo dataset is exactly what `studio demo --seed 0` generates."""

import json
from pathlib import Path

from studio.cli.main import main
from studio.demo import generate_demo
from studio.recordings.dataset import load_dataset, recording_file_name, summarize

DEMO = Path(__file__).resolve().parents[1] / "sessions" / "demo"


def test_committed_demo_equals_regeneration():
    stored = load_dataset(DEMO).recordings
    fresh = generate_demo(seed=0)
    assert len(stored) == len(fresh)
    for rec in fresh:
        stem = recording_file_name(rec)[: -len(".mcap")]
        assert stem in stored, f"{stem} missing from {DEMO}"
        assert stored[stem].same_as(rec), f"{stem} differs from a regeneration"


def test_demo_dataset_shape():
    summary = summarize(load_dataset(DEMO).recordings)
    assert len(summary["labels"]) == 15
    for label, info in summary["labels"].items():
        assert info["recordings"] >= 10 and len(info["subjects"]) >= 3, label
    size = sum(p.stat().st_size for p in DEMO.glob("*.mcap"))
    assert size < 8e6, f"demo dataset grew to {size / 1e6:.1f} MB"


def test_demo_command_regenerates_and_replaces(tmp_path, capsys):
    out = tmp_path / "demo"
    out.mkdir()
    (out / "stale.mcap").write_bytes(b"old")
    assert (
        main(
            ["demo", "--out", str(out), "--seed", "3", "--operators", "3", "--demos", "1", "--json"]
        )
        == 0
    )
    doc = json.loads(capsys.readouterr().out)
    assert doc["recordings"] == 45
    names = sorted(p.name for p in out.iterdir())
    assert "stale.mcap" not in names and len(names) == 45
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no staging left
    again = generate_demo(seed=3, n_operators=3, demos_per_operator=1)
    stored = load_dataset(out).recordings
    assert all(stored[recording_file_name(r)[:-5]].same_as(r) for r in again)
