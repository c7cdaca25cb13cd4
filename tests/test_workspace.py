"""The application core: exploring vs training, held-out classification, the library rule."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from studio.errors import FormatError, NotFoundError, ParameterError
from studio.primitives import GraspLibrary
from studio.recognition.ts_evaluation import TSSplitRecogniser
from studio.recordings.dataset import load_dataset
from studio.spec import ModelSpec
from studio.workspace import Workspace

REPO = Path(__file__).resolve().parents[1]
GRASPS = ("cylinder", "hammer", "screwdriver", "small_plane")


@pytest.fixture(scope="module")
def recordings():
    recs = load_dataset(REPO / "sessions" / "demo").recordings
    return {k: r for k, r in recs.items() if r.label in GRASPS}


@pytest.fixture
def ws(recordings):
    return Workspace.of_recordings(recordings)


def test_exploring_leaves_the_library_unchanged(ws):
    ws.fit_all(ModelSpec(n_clusters=6))
    before = ws.library
    one = ws.explore(ModelSpec(n_clusters=6), recording_ids=["cylinder__op1__00"])
    assert one.primitive.n_demos_ == 1 and not one.in_library
    assert ws.library is before
    other = ws.explore(ModelSpec(n_clusters=9), label="hammer")
    assert ws.library is before and other.primitive.spec.n_clusters == 9


def test_the_library_restarts_only_when_its_parameters_change(ws):
    ws.fit_all(ModelSpec(n_clusters=6))
    first = ws.library
    kept = ws.fit(ModelSpec(n_clusters=6, norm="fro"), label="hammer")
    assert not kept.library_restarted and ws.library.labels == first.labels
    assert ws.library is not first and first["hammer"] is not ws.library["hammer"]
    restarted = ws.fit(ModelSpec(n_clusters=8), label="hammer")
    assert restarted.in_library and restarted.library_restarted
    assert ws.library.labels == ["hammer"] and first.labels == sorted(GRASPS)  # a new value
    with pytest.raises(TypeError):
        ws.library.primitives["x"] = first["hammer"]  # read-only


@pytest.mark.parametrize("combine", ["mean", "nearest", "pooled"])
def test_classify_is_held_out_and_equals_leave_one_out(ws, recordings, combine):
    # the paper's classifier, as TSSplitRecogniser scores it (knn: tests/test_classifiers.py)
    spec = ModelSpec(n_clusters=8, combine=combine, classifier="centres", features="fingertips")
    ws.fit_all(spec)
    ids = list(recordings)
    picked = ids[::7]
    results = ws.classify(picked)
    loo = TSSplitRecogniser(list(recordings.values()), spec.model_params(), combine, "l1", 33)
    for rec_id, res in zip(picked, results, strict=True):
        k = ids.index(rec_id)
        train = np.array([i for i in range(len(ids)) if i != k])
        labels, norms = loo.norms(train, np.array([k]))
        expected = dict(zip(labels, norms[0], strict=True))
        got = dict(zip(res.ranking.classes, res.ranking.norms, strict=True))
        assert got.keys() == expected.keys()
        for label in labels:
            assert got[label] == pytest.approx(expected[label], rel=1e-9, abs=1e-12)
        assert res.held_out and res.ranking.seen_in_training == (recordings[rec_id].label,)
        assert min(res.ranking.norms) > 0
        assert sum(res.ranking.confidences) == pytest.approx(1.0)


def test_in_sample_says_so_and_a_renamed_copy_is_recognised(ws, recordings):
    ws.fit_all(ModelSpec(n_clusters=8))
    rec = recordings["hammer__op2__01"]
    copy = rec.replace(label="mystery", subject="someone", source="elsewhere.mcap")
    held, seen = ws.classify([copy]), ws.classify([copy], in_sample=True)
    assert held[0].ranking.seen_in_training == ("hammer",) and held[0].held_out
    assert seen[0].ranking.seen_in_training == ("hammer",) and not seen[0].held_out
    assert "seen in training" in seen[0].to_dict()["answer"]
    i = held[0].ranking.classes.index("hammer")
    j = seen[0].ranking.classes.index("hammer")
    assert held[0].ranking.norms[i] > seen[0].ranking.norms[j]
    other = recordings["cylinder__op1__00"]
    fresh = other.replace(t=other.t * 1.01)  # another recording: no model saw it
    assert ws.classify([fresh])[0].ranking.seen_in_training == ()


def test_a_grasp_of_one_demonstration_is_left_out_when_held_out(recordings):
    subset = {k: r for k, r in recordings.items() if r.label != "hammer"}
    subset["hammer__op1__00"] = recordings["hammer__op1__00"]
    ws = Workspace.of_recordings(subset)
    ws.fit_all(ModelSpec(n_clusters=6))
    (res,) = ws.classify(["hammer__op1__00"])
    assert res.ranking.left_out == ("hammer",) and "hammer" not in res.ranking.classes


def test_pooled_held_out_needs_the_other_demonstrations(recordings):
    ws = Workspace.of_recordings(recordings)
    lib = ws.fit_all(ModelSpec(n_clusters=6, combine="pooled", classifier="centres"))
    alone = Workspace.of_recordings({}, lib)
    with pytest.raises(
        ParameterError,
        match="not in this dataset, so its pooled model cannot be refitted.*--in-sample",
    ):
        alone.classify([recordings["hammer__op1__00"]])
    assert alone.classify([recordings["hammer__op1__00"]], in_sample=True)[0].best


def test_library_file_keeps_provenance_and_old_files_load(ws, tmp_path, recordings):
    ws.fit_all(ModelSpec(n_clusters=6))
    path = ws.library.save(tmp_path / "lib.json")
    back = GraspLibrary.load(path)
    assert back.spec == ws.library.spec
    assert back["hammer"].trained_on_ == ws.library["hammer"].trained_on_
    reloaded = Workspace.of_recordings(recordings, back)
    assert reloaded.classify(["hammer__op1__00"])[0].held_out
    doc = json.loads(path.read_text())  # the same library as a version-1 file
    old = {
        "format": "grasp-studio.library",
        "version": 1,
        "params": {"model": {"n_clusters": 6, "m": 2.0}, "combine": "mean", "n_steps": 33},
        "grasps": {
            k: {
                **{f: g[f] for f in g if f not in ("trained_on", "demo_joint_centers")},
                "combine": "mean",
                "n_steps": 33,
            }
            for k, g in doc["grasps"].items()
        },
    }
    legacy = GraspLibrary.from_dict(old)
    assert legacy.spec == ModelSpec(n_clusters=6) and legacy["hammer"].trained_on_ == ()
    np.testing.assert_array_equal(legacy["hammer"].centers_, back["hammer"].centers_)
    with pytest.raises(FormatError, match="not supported by this studio"):
        GraspLibrary.from_dict({**old, "params": {**old["params"], "model": {"tol": 1e-9}}})
    doc["grasps"]["hammer"]["duration"] = float("nan")
    with pytest.raises(ValueError):
        GraspLibrary.from_dict(doc).save(tmp_path / "nan.json")  # NaN is never written


def test_errors_name_what_was_wrong(ws):
    with pytest.raises(ParameterError, match="library holds no grasp models"):
        ws.classify(["hammer__op1__00"])
    with pytest.raises(NotFoundError, match="unknown grasp 'teapot'.*cylinder"):
        ws.explore(ModelSpec(), label="teapot")
    with pytest.raises(NotFoundError, match="unknown recording 'nope'"):
        ws.explore(ModelSpec(), recording_ids=["nope"])
    with pytest.raises(ParameterError, match="several grasps"):
        ws.explore(ModelSpec(), recording_ids=["hammer__op1__00", "cylinder__op1__00"])
