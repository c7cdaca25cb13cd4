"""Grasp primitives and the library file: fitting, centre matrices, JSON round trip."""

import json

import numpy as np
import pytest

from studio.errors import FormatError, NotFittedError, ParameterError
from studio.hand.joints import FINGERS
from studio.primitives import GraspLibrary, GraspPrimitive
from studio.primitives.normalise import resample, step_times
from studio.recordings.dataset import load_dataset
from studio.spec import ModelSpec

SPEC = ModelSpec(n_clusters=6, m=2.0, m_proj=2.0, method="fce", combine="pooled")


@pytest.fixture(scope="module")
def all_demo_recs():
    from pathlib import Path

    recs = load_dataset(Path(__file__).resolve().parents[1] / "sessions" / "demo").recordings
    return list(recs.values())


@pytest.fixture(scope="module")
def demo_recs(all_demo_recs):
    return [r for r in all_demo_recs if r.label in ("cylinder", "small_plane", "penholder")]


@pytest.fixture(scope="module")
def demo_arrays(all_demo_recs):
    """Normalised fingertips (D, 5, 33, 3) and joint angles (D, 33, 20) of every demo grasp."""
    from collections import defaultdict

    from studio.primitives.library import KinematicsCache
    from studio.primitives.normalise import normalised_demo

    cache = KinematicsCache()
    by_label = defaultdict(list)
    for rec in all_demo_recs:
        by_label[rec.label].append(normalised_demo(rec, cache, 33))
    return {
        label: (np.stack([p[0] for p in pairs]), np.stack([p[1] for p in pairs]))
        for label, pairs in sorted(by_label.items())
    }


def test_resample_keeps_ends_and_is_linear():
    t = np.array([0.0, 0.5, 2.0])
    v = np.array([[0.0], [1.0], [4.0]])
    out = resample(t, v, 5)
    # t = 0, .5, 1, 1.5, 2 s: the second segment rises 3 over 1.5 s
    np.testing.assert_allclose(
        out[:, 0], [0.0, 1.0, 1.0 + 3.0 * (0.5 / 1.5), 1.0 + 3.0 * (1.0 / 1.5), 4.0]
    )
    assert resample(t, np.stack([v, 2 * v]), 5).shape == (2, 5, 1)
    assert step_times(33)[0] == 1 and step_times(33)[-1] == 33


@pytest.mark.parametrize("combine", ["pooled", "mean", "nearest"])
def test_primitive_shapes_and_error(demo_recs, combine):
    from studio.primitives.library import KinematicsCache

    demos = [r for r in demo_recs if r.label == "cylinder"]
    prim = GraspPrimitive("cylinder", SPEC.replace(combine=combine)).fit(demos, KinematicsCache())
    assert prim.centers_.shape == (5, 6, 3)
    assert prim.demo_centers_.shape == ((1 if combine == "pooled" else len(demos)), 5, 6, 3)
    tc = prim.fingertip_model_.time_centers_
    assert np.all(np.diff(tc, axis=1) > 0)  # sorted by time
    tips = prim.fingertips(step_times(33))
    assert tips.shape == (5, 33, 3)
    q = prim.joint_angles(np.linspace(1, 33, 7))
    assert q.shape == (7, 20) and np.all(np.isfinite(q))
    # the model follows the demonstrations: RMS error well below the motion's extent
    summary = prim.summary()
    extent_mm = 1e3 * np.ptp(tips, axis=1).max()
    assert max(summary["fingertip_rms_mm"].values()) < 0.2 * extent_mm


def test_mean_centres_are_fitted_on_first_use_and_equal_each_demos_own_fit(demo_recs):
    from studio.fuzzy import TimeClusterModel
    from studio.primitives.library import KinematicsCache
    from studio.primitives.normalise import normalised_demo

    demos = [r for r in demo_recs if r.label == "penholder"]
    cache = KinematicsCache()
    tips = np.stack([normalised_demo(r, cache, 33)[0] for r in demos])
    prim = GraspPrimitive("penholder", SPEC.replace(combine="mean")).fit(demos, cache)
    assert prim.__dict__["_demo_centers"] is None  # not computed by fit
    own = np.stack(
        [
            TimeClusterModel(**SPEC.model_params()).fit(step_times(33), d).output_centers_
            for d in tips
        ]
    )
    np.testing.assert_allclose(prim.demo_centers_, own, atol=1e-12)
    np.testing.assert_allclose(prim.centers_, own.mean(axis=0), atol=1e-12)
    doc = prim.to_dict()
    back = GraspPrimitive.from_dict(json.loads(json.dumps(doc)), SPEC.replace(combine="mean"))
    np.testing.assert_allclose(back.centers_, prim.centers_, atol=1e-12)
    with pytest.raises(AttributeError):
        _ = GraspPrimitive("x", SPEC.replace(combine="mean")).centers_


def test_a_lazy_joint_model_equals_the_one_fitted_at_once(demo_recs):
    from studio.primitives.library import KinematicsCache
    from studio.primitives.normalise import normalised_demo

    demos = [r for r in demo_recs if r.label == "small_plane"]
    cache = KinematicsCache()
    pairs = [normalised_demo(r, cache, 33) for r in demos]
    tips, q = np.stack([p[0] for p in pairs]), np.stack([p[1] for p in pairs])
    eager = GraspPrimitive("small_plane", SPEC).fit_arrays(tips, q)
    lazy = GraspPrimitive("small_plane", SPEC).fit_arrays(tips, q, lazy_joints=True)
    assert eager.joints_fitted and not lazy.joints_fitted
    assert "joint_rms_deg" not in lazy.summary(joints=False) and not lazy.joints_fitted
    t = np.linspace(1, 33, 50)
    np.testing.assert_allclose(lazy.fingertips(t), eager.fingertips(t), atol=1e-12)
    np.testing.assert_allclose(lazy.joint_angles(t), eager.joint_angles(t), atol=1e-9)
    assert lazy.joints_fitted
    assert lazy.summary()["joint_rms_deg"] == pytest.approx(eager.summary()["joint_rms_deg"])


def test_unfitted_and_bad_parameters():
    prim = GraspPrimitive("x", SPEC)
    with pytest.raises(NotFittedError, match="not fitted"):
        prim.fingertips([1.0])
    with pytest.raises(ParameterError, match="valid choices: 'mean', 'pooled', 'nearest'"):
        GraspPrimitive("x", SPEC.replace(combine="median")).fit_arrays(
            np.zeros((1, 5, 33, 3)), np.zeros((1, 33, 20))
        )
    with pytest.raises(ParameterError, match=r"shape \(D, 5, 33, 3\)"):
        GraspPrimitive("x", SPEC).fit_arrays(np.zeros((1, 4, 33, 3)), np.zeros((1, 33, 20)))


def test_library_round_trip(tmp_path, demo_recs):
    lib = GraspLibrary.from_recordings(demo_recs, SPEC.replace(combine="mean"))
    assert lib.labels == ["cylinder", "penholder", "small_plane"]
    path = lib.save(tmp_path / "lib.json")
    back = GraspLibrary.load(path)
    t = np.linspace(0.5, 34.0, 50)  # between steps and outside the fitted range
    for label in lib.labels:
        np.testing.assert_allclose(
            back[label].fingertips(t), lib[label].fingertips(t), rtol=0, atol=1e-12
        )
        np.testing.assert_allclose(
            back[label].joint_angles(t), lib[label].joint_angles(t), rtol=0, atol=1e-12
        )
        assert np.array_equal(back[label].centers_, lib[label].centers_)
    doc = json.loads(path.read_text())
    assert doc["format"] == "grasp-studio.library" and doc["version"] == 2


def test_fit_is_repeatable(demo_recs):
    a = GraspLibrary.from_recordings(demo_recs, SPEC)
    b = GraspLibrary.from_recordings(demo_recs, SPEC)
    for label in a.labels:
        assert np.array_equal(a[label].centers_, b[label].centers_)


def test_library_errors(tmp_path, demo_recs):
    lib = GraspLibrary.from_recordings(demo_recs[:3], SPEC)
    with pytest.raises(ParameterError, match="no grasp 'hammer'.*cylinder"):
        lib["hammer"]
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(FormatError, match="not valid JSON"):
        GraspLibrary.load(bad)
    bad.write_text(json.dumps({"format": "grasp-studio.library", "version": 99}))
    with pytest.raises(FormatError, match="version 99 is not supported"):
        GraspLibrary.load(bad)
    bad.write_text(json.dumps({"format": "grasp-studio.library", "version": 1, "params": {}}))
    with pytest.raises(FormatError, match="malformed"):
        GraspLibrary.load(bad)
    with pytest.raises(FormatError, match="no such library"):
        GraspLibrary.load(tmp_path / "missing.json")


def test_time_centres_cover_time_evenly_for_every_demo_grasp(demo_arrays):
    """The trajectory models (fitted on the mean trajectory) space their time centres as the
    paper's do: spacing CV at most 0.10 for every finger of every demo grasp at c = 10
    (measured at most 0.044 for fingertips, 0.056 for joint angles; a fit of the pooled
    demonstrations bunched the thumb's to 0.30, benchmarks/bench_time_centres.py)."""
    assert len(demo_arrays) == 15
    for label, (tips, q) in demo_arrays.items():
        prim = GraspPrimitive(label, ModelSpec(n_clusters=10)).fit_arrays(tips, q)
        for name, model in (("fingertips", prim.fingertip_model_), ("joints", prim.joint_model_)):
            gaps = np.diff(model.time_centers_, axis=1)
            cv = gaps.std(axis=1) / gaps.mean(axis=1)
            assert cv.max() <= 0.10, f"{label} {name}: spacing CV {np.round(cv, 3)}"


def test_approximation_falls_with_c_and_spread_does_not(demo_arrays):
    tips, q = demo_arrays["cylinder"]
    summaries = [
        GraspPrimitive("cylinder", ModelSpec(n_clusters=c)).fit_arrays(tips, q).summary()
        for c in (4, 8, 14)
    ]
    for key in ("approximation_mm", "joint_approximation_deg"):
        means = [np.mean(list(s[key].values())) for s in summaries]
        assert means[0] > means[1] > means[2] > 0, (key, means)
    for key in ("spread_mm", "joint_spread_deg"):
        assert summaries[0][key] == summaries[1][key] == summaries[2][key]  # exactly
        assert min(summaries[0][key].values()) > 0
    # the spread is the data's: RMS of the demonstrations about their mean, per finger
    spread = 1e3 * np.sqrt(np.mean((tips - tips.mean(axis=0)) ** 2, axis=(0, 2, 3)))
    np.testing.assert_allclose(list(summaries[0]["spread_mm"].values()), spread, atol=1e-4)
    # and the old single figure is the RMS against every demonstration: sqrt(a^2 + s^2)
    prim = GraspPrimitive("cylinder", ModelSpec(n_clusters=8)).fit_arrays(tips, q)
    pred = prim.fingertips(step_times(33))
    against_all = 1e3 * np.sqrt(np.mean((pred[None] - tips) ** 2, axis=(0, 2, 3)))
    np.testing.assert_allclose(
        list(prim.summary()["fingertip_rms_mm"].values()), against_all, atol=1e-4
    )


def test_summary_errors_survive_the_file_and_old_files_report_what_they_can(demo_arrays):
    tips, q = demo_arrays["penholder"]
    prim = GraspPrimitive("penholder", SPEC.replace(combine="mean")).fit_arrays(tips, q)
    doc = json.loads(json.dumps(prim.to_dict()))
    back = GraspPrimitive.from_dict(doc, SPEC.replace(combine="mean"))
    assert back.summary() == prim.summary()
    assert all(
        v >= 0 for key in ("approximation_mm", "spread_mm") for v in back.summary()[key].values()
    )
    np.testing.assert_allclose(back.center_times_, prim.center_times_)
    old = {
        k: v
        for k, v in doc.items()
        if k
        not in (
            "mean_fingertips",
            "fingertip_spread",
            "mean_joints",
            "joint_spread",
            "demo_time_centers",
        )
    }
    legacy = GraspPrimitive.from_dict(old, SPEC.replace(combine="mean"))
    summary = legacy.summary()
    assert "approximation_mm" not in summary and "spread_mm" not in summary
    assert set(summary["fingertip_rms_mm"]) == set(summary["joint_rms_deg"]) == set(FINGERS)
    # without stored demonstration time centres V is drawn at the model's time centres
    np.testing.assert_array_equal(legacy.center_times_, legacy.fingertip_model_.time_centers_)


def test_one_demonstration_has_no_spread_and_pooled_v_is_the_pooled_fit(demo_arrays):
    from studio.fuzzy import TimeClusterModel

    tips, q = demo_arrays["small_plane"]
    one = GraspPrimitive("small_plane", SPEC).fit_arrays(tips[:1], q[:1]).summary()
    assert set(one["spread_mm"].values()) == {0.0}
    assert one["fingertip_rms_mm"] == one["approximation_mm"]
    pooled = GraspPrimitive("small_plane", SPEC.replace(combine="pooled")).fit_arrays(tips, q)
    ref = TimeClusterModel(**SPEC.model_params()).fit(
        np.tile(step_times(33), len(tips)), tips.transpose(1, 0, 2, 3).reshape(5, -1, 3)
    )
    np.testing.assert_allclose(pooled.centers_, ref.output_centers_, atol=1e-8)
    np.testing.assert_allclose(pooled.center_times_, ref.time_centers_, atol=1e-6)
    # the trajectory model is the mean trajectory's, in every combine mode
    mean_fit = TimeClusterModel(**SPEC.model_params()).fit(step_times(33), tips.mean(axis=0))
    np.testing.assert_allclose(
        pooled.fingertip_model_.time_centers_, mean_fit.time_centers_, atol=1e-6
    )
