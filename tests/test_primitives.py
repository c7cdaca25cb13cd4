"""Grasp primitives and the library file: fitting, centre matrices, JSON round trip."""

import json

import numpy as np
import pytest

from studio.errors import FormatError, NotFittedError, ParameterError
from studio.primitives import GraspLibrary, GraspPrimitive
from studio.primitives.normalise import resample, step_times
from studio.recordings.dataset import load_dataset

PARAMS = {"n_clusters": 6, "m": 2.0, "m_proj": 2.0, "method": "fce"}


@pytest.fixture(scope="module")
def demo_recs():
    from pathlib import Path

    recs = load_dataset(Path(__file__).resolve().parents[1] / "sessions" / "demo").recordings
    return [r for r in recs.values() if r.label in ("cylinder", "small_plane", "penholder")]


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
    prim = GraspPrimitive("cylinder", PARAMS, combine=combine).fit(demos, KinematicsCache())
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
    prim = GraspPrimitive("penholder", PARAMS, combine="mean").fit(demos, cache)
    assert prim.__dict__["_demo_centers"] is None  # not computed by fit
    own = np.stack(
        [TimeClusterModel(**PARAMS).fit(step_times(33), d).output_centers_ for d in tips]
    )
    np.testing.assert_allclose(prim.demo_centers_, own, atol=1e-12)
    np.testing.assert_allclose(prim.centers_, own.mean(axis=0), atol=1e-12)
    doc = prim.to_dict()
    back = GraspPrimitive.from_dict(json.loads(json.dumps(doc)), PARAMS)
    np.testing.assert_allclose(back.centers_, prim.centers_, atol=1e-12)
    with pytest.raises(AttributeError):
        _ = GraspPrimitive("x", PARAMS, combine="mean").centers_


def test_a_lazy_joint_model_equals_the_one_fitted_at_once(demo_recs):
    from studio.primitives.library import KinematicsCache
    from studio.primitives.normalise import normalised_demo

    demos = [r for r in demo_recs if r.label == "small_plane"]
    cache = KinematicsCache()
    pairs = [normalised_demo(r, cache, 33) for r in demos]
    tips, q = np.stack([p[0] for p in pairs]), np.stack([p[1] for p in pairs])
    eager = GraspPrimitive("small_plane", PARAMS).fit_arrays(tips, q)
    lazy = GraspPrimitive("small_plane", PARAMS).fit_arrays(tips, q, lazy_joints=True)
    assert eager.joints_fitted and not lazy.joints_fitted
    assert "joint_rms_deg" not in lazy.summary(joints=False) and not lazy.joints_fitted
    t = np.linspace(1, 33, 50)
    np.testing.assert_allclose(lazy.fingertips(t), eager.fingertips(t), atol=1e-12)
    np.testing.assert_allclose(lazy.joint_angles(t), eager.joint_angles(t), atol=1e-9)
    assert lazy.joints_fitted
    assert lazy.summary()["joint_rms_deg"] == pytest.approx(eager.summary()["joint_rms_deg"])


def test_unfitted_and_bad_parameters():
    prim = GraspPrimitive("x", PARAMS)
    with pytest.raises(NotFittedError, match="not fitted"):
        prim.fingertips([1.0])
    with pytest.raises(ParameterError, match="valid: 'pooled', 'mean', 'nearest'"):
        GraspPrimitive("x", PARAMS, combine="median").fit_arrays(
            np.zeros((1, 5, 33, 3)), np.zeros((1, 33, 20))
        )
    with pytest.raises(ParameterError, match=r"shape \(D, 5, 33, 3\)"):
        GraspPrimitive("x", PARAMS).fit_arrays(np.zeros((1, 4, 33, 3)), np.zeros((1, 33, 20)))


def test_library_round_trip(tmp_path, demo_recs):
    lib = GraspLibrary(PARAMS, combine="mean").fit(demo_recs)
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
    assert doc["format"] == "grasp-studio.library" and doc["version"] == 1


def test_fit_is_repeatable(demo_recs):
    a = GraspLibrary(PARAMS).fit(demo_recs)
    b = GraspLibrary(PARAMS).fit(demo_recs)
    for label in a.labels:
        assert np.array_equal(a[label].centers_, b[label].centers_)


def test_library_errors(tmp_path, demo_recs):
    lib = GraspLibrary(PARAMS).fit(demo_recs[:3])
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
