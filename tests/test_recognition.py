"""TS recognition (eq. 10-12): norms, merged classes, held-out accuracy on the demo data."""

import json
from pathlib import Path

import numpy as np
import pytest

from studio.cli.main import main
from studio.errors import ParameterError
from studio.primitives import GraspLibrary
from studio.recognition.classify import classify, matrix_norms, rank_norms
from studio.recognition.merge import PAPER_GROUPS, ClassMerger, parse_groups
from studio.recognition.ts_evaluation import ts_held_out_predictions
from studio.recordings.dataset import load_dataset
from studio.spec import ModelSpec

DEMO = Path(__file__).resolve().parents[1] / "sessions" / "demo"
PARAMS = {"n_clusters": 10, "m": 2.0}


@pytest.fixture(scope="module")
def demo():
    return list(load_dataset(DEMO).recordings.values())


def test_matrix_norms():
    diff = np.zeros((5, 2, 3))
    diff[0, 0, 0], diff[4, 1, 2] = 3.0, -4.0
    assert matrix_norms(diff, "l1") == 7.0
    assert matrix_norms(diff, "fro") == 5.0
    with pytest.raises(ParameterError, match="valid: 'l1', 'fro'"):
        matrix_norms(diff, "max")


def test_merge_groups_and_ranking():
    labels = ["hammer", "screwdriver", "penholder", "cylinder"]
    merger = ClassMerger([("hammer", "screwdriver", "penholder")], labels)
    assert (
        merger("screwdriver") == "hammer+screwdriver+penholder" and merger("cylinder") == "cylinder"
    )
    rk = rank_norms(np.array([3.0, 1.0, 5.0, 2.0]), labels, merger)
    assert rk.classes == ("hammer+screwdriver+penholder", "cylinder") and rk.norms == (1.0, 2.0)
    assert parse_groups("paper") == PAPER_GROUPS
    assert parse_groups("a,b;c,d,e") == (("a", "b"), ("c", "d", "e"))
    with pytest.raises(ParameterError, match="at least two labels"):
        parse_groups("a")
    with pytest.raises(ParameterError, match="unknown grasp.*'cylinder'"):
        ClassMerger([("cylinder", "nope")], labels)
    with pytest.raises(ParameterError, match="more than one merge group"):
        ClassMerger([("hammer", "cylinder"), ("hammer", "penholder")], labels)


def test_held_out_recognition_on_demo(demo):
    """Every demo recording recognised by models fitted without it (leave one out)."""
    predicted = ts_held_out_predictions(demo, PARAMS, scheme="loo", combine="mean")
    truth = np.array([r.label for r in demo])
    rates = [np.mean(np.array(predicted)[truth == g] == g) for g in sorted(set(truth))]
    assert np.mean(rates) >= 0.85, f"mean leave-one-out rate {np.mean(rates):.3f} (measured 0.933)"


def test_leave_one_operator_out_beats_the_paper(demo):
    predicted = ts_held_out_predictions(demo, PARAMS, scheme="loso", combine="mean")
    acc = np.mean([p == r.label for p, r in zip(predicted, demo, strict=True)])
    assert acc > 0.665, f"leave-one-operator-out {acc:.3f} is not above the paper's 66.5 %"


def test_classify_ranks_all_models_true_grasp_first(demo):
    train = [r for r in demo if r.subject != "op4"]
    test = [r for r in demo if r.subject == "op4"][::6]
    lib = GraspLibrary.from_recordings(train, ModelSpec.from_legacy(PARAMS, combine="mean"))
    rankings = classify(test, lib)
    assert all(len(rk.classes) == 15 and list(rk.norms) == sorted(rk.norms) for rk in rankings)
    hits = np.mean([rk.best == r.label for rk, r in zip(rankings, test, strict=True)])
    assert hits >= 0.7
    merged = classify(test, lib, merge_groups=PAPER_GROUPS)
    assert all(len(rk.classes) == 15 - 4 for rk in merged)


def test_classify_and_evaluate_cli(tmp_path, demo, capsys):
    subset = tmp_path / "ds"
    subset.mkdir()
    keep = ["cylinder", "small_plane", "penholder"]
    for p in sorted(DEMO.glob("*.mcap")):
        if p.name.split("__")[0] in keep:
            (subset / p.name).write_bytes(p.read_bytes())
    lib = tmp_path / "lib.json"
    one = sorted(subset.glob("penholder*.mcap"))[0]
    held_out = tmp_path / one.name
    one.rename(held_out)  # the library never sees the recording it classifies
    assert main(["fit", str(subset), "--out", str(lib), "--json"]) == 0
    capsys.readouterr()
    assert main(["classify", str(held_out), "--models", str(lib), "--classifier", "centres",
                 "--json"]) == 0  # fmt: skip
    doc = json.loads(capsys.readouterr().out)
    assert [r["grasp"] for r in doc["results"][0]["ranking"]][0] == "penholder"
    assert len(doc["results"][0]["ranking"]) == 3
    centres = {r["grasp"]: r["norm"] for r in doc["results"][0]["ranking"]}
    assert main(["classify", str(held_out), "--models", str(lib), "--classifier", "knn",
                 "--neighbours", "1", "--json"]) == 0  # fmt: skip
    knn = json.loads(capsys.readouterr().out)["results"][0]["ranking"]
    assert knn[0]["grasp"] == "penholder"
    assert {r["grasp"]: r["norm"] for r in knn} != centres  # the option reached the ranking
    out = tmp_path / "report.json"
    png = tmp_path / "confusion.png"
    assert (
        main(
            ["evaluate", str(subset), "--baselines", "none", "--json", str(out), "--plot", str(png)]
        )
        == 0
    )
    report = json.loads(out.read_text())
    assert report["results"][0]["method"] == "ts" and report["results"][0]["mean_rate"] > 0.8
    assert png.stat().st_size > 10_000
    assert main(["evaluate", str(subset), "--baselines", "svm"]) == 2
    assert "valid: 'hmm', 'dtw', 'none'" in capsys.readouterr().err
    assert (
        main(["evaluate", str(subset), "--baselines", "none", "--plot", str(tmp_path / "c.txt")])
        == 2
    )
    assert "unknown image type '.txt'" in capsys.readouterr().err
    assert (
        main(["plot-model", str(lib), "--grasp", "penholder", "--out", str(tmp_path / "f.doc")])
        == 2
    )
    assert "valid: '.png'" in capsys.readouterr().err


def test_evaluate_cli_tunes_prints_intervals_and_stage_lines(tmp_path, capsys):
    subset = tmp_path / "ds"
    subset.mkdir()
    for p in sorted(DEMO.glob("*.mcap")):
        if p.name.split("__")[0] in ("cylinder", "small_plane", "penholder"):
            (subset / p.name).write_bytes(p.read_bytes())
    args = ["evaluate", str(subset), "--scheme", "kfold", "--folds", "3", "--clusters", "6"]
    assert main([*args, "--baselines", "dtw", "--tune"]) == 0
    captured = capsys.readouterr()
    assert "95 % CI" in captured.out and "McNemar" in captured.out
    assert "tuned (nested cross-validation)" in captured.out
    # standard error is not a terminal here: one line per stage instead of a bar
    assert "evaluate: ts started (3 folds)" in captured.err
    assert "evaluate: dtw done in" in captured.err
    assert main([*args, "--baselines", "none", "--classifier", "knn"]) == 0
    out = capsys.readouterr().out
    assert "tuned" not in out and "calibration error" in out and "answering unknown" in out
