"""Baseline recognisers: DTW against a naive reference, held-out accuracy, API contract."""

from __future__ import annotations

import math

import numpy as np
import pytest

from studio.errors import NotFittedError, ParameterError
from studio.hand.joints import JOINT_NAMES
from studio.recognition.baselines import (
    DTWNearestNeighbour,
    HMMClassifier,
    cross_validate,
    dtw_distance,
    dtw_distances,
)
from studio.recordings.recording import Recording

CONSTANT_JOINT = JOINT_NAMES.index("middle_abd")


def _class_shapes(rng, n_classes=3):
    """Per class: final posture (20,) [rad] and closing time of each joint in [0, 1]."""
    postures = rng.uniform(0.2, 1.4, (n_classes, len(JOINT_NAMES)))
    timing = rng.uniform(0.3, 0.7, (n_classes, len(JOINT_NAMES)))
    # class "c" closes to the same posture as "b", but in the reverse joint order
    postures[2] = postures[1]
    timing[2] = 1.0 - timing[1]
    return postures, timing


def synthetic_recordings(per_class_subject=3, subjects=3, seed=0):
    """3 grasp classes x subjects x demos, noisy, time-warped, middle_abd constant at 0."""
    rng = np.random.default_rng(seed)
    postures, timing = _class_shapes(np.random.default_rng(1234))
    recs = []
    for c, label in enumerate("abc"):
        for s in range(subjects):
            offset = rng.normal(0.0, 0.05, len(JOINT_NAMES))  # the operator's calibration
            for demo in range(per_class_subject):
                n = int(rng.integers(40, 90))
                t = np.sort(rng.uniform(0.0, rng.uniform(1.0, 2.0), n))
                t = t + np.arange(n) * 1e-6  # strictly increasing
                u = ((t - t[0]) / (t[-1] - t[0])) ** rng.uniform(0.7, 1.4)  # time warp
                closing = 1.0 / (1.0 + np.exp(-(u[:, None] - timing[c]) / 0.06))
                q = postures[c] * closing + offset + rng.normal(0.0, 0.03, (n, len(JOINT_NAMES)))
                q[:, CONSTANT_JOINT] = 0.0
                recs.append(Recording(t=t, q=q, label=label, subject=f"s{s}", demo_index=demo))
    return recs


@pytest.fixture(scope="module")
def recordings():
    return synthetic_recordings()


def naive_dtw(a, b, radius=math.inf):
    """Textbook O(n l) double loop, the reference for the vectorised sweep."""
    n, m = len(a), len(b)
    acc = np.full((n + 1, m + 1), np.inf)
    acc[0, 0] = 0.0
    for i in range(1, n + 1):
        for j in range(1, m + 1):
            if abs(i - j) <= radius:
                local = math.sqrt(float(np.sum((a[i - 1] - b[j - 1]) ** 2)))
                acc[i, j] = local + min(acc[i - 1, j], acc[i, j - 1], acc[i - 1, j - 1])
    return acc[n, m]


# ---------------------------------------------------------------------------- DTW


@pytest.mark.parametrize("window", [None, 0.0, 0.1, 0.3])
def test_dtw_matches_naive_reference(window):
    rng = np.random.default_rng(3)
    queries = [rng.normal(size=(int(rng.integers(1, 14)), 3)) for _ in range(4)]
    references = [rng.normal(size=(int(rng.integers(1, 14)), 3)) for _ in range(5)]
    got = dtw_distances(queries, references, window)
    assert got.shape == (4, 5)
    for q, a in enumerate(queries):
        for m, b in enumerate(references):
            radius = math.inf
            if window is not None:
                radius = max(math.ceil(window * max(len(a), len(b))), abs(len(a) - len(b)))
            assert got[q, m] == pytest.approx(naive_dtw(a, b, radius), rel=1e-12, abs=1e-12)
            assert dtw_distance(a, b, window) == pytest.approx(got[q, m], rel=1e-12)


def test_dtw_prefers_a_time_warped_copy_over_another_sequence():
    rng = np.random.default_rng(5)
    u = np.linspace(0.0, 1.0, 60)
    a = np.stack([np.sin(2 * np.pi * u), np.cos(3 * np.pi * u), u**2], axis=1)
    warped_u = np.linspace(0.0, 1.0, 45) ** 1.5
    warped = np.stack(
        [np.sin(2 * np.pi * warped_u), np.cos(3 * np.pi * warped_u), warped_u**2], axis=1
    )
    other = a[::-1] + rng.normal(0.0, 0.01, a.shape)
    assert dtw_distance(a, a) == 0.0
    assert dtw_distance(a, warped) < 0.25 * dtw_distance(a, other)
    assert dtw_distance(a, warped) == pytest.approx(dtw_distance(warped, a), rel=1e-12)


@pytest.mark.parametrize(
    "queries, references, window",
    [
        ([np.zeros((3, 2))], [np.zeros((3, 3))], None),  # k differs
        ([np.zeros(3)], [np.zeros((3, 1))], None),  # 1-D
        ([], [np.zeros((3, 1))], None),
        ([np.zeros((3, 1))], [np.zeros((3, 1))], 1.5),
    ],
)
def test_dtw_rejects_bad_input(queries, references, window):
    with pytest.raises(ParameterError):
        dtw_distances(queries, references, window)


# ---------------------------------------------------------------------------- recognisers

MODELS = [
    pytest.param(lambda: DTWNearestNeighbour(), id="dtw"),
    pytest.param(lambda: DTWNearestNeighbour(window=0.1, n_steps=None), id="dtw-raw-band"),
    pytest.param(lambda: HMMClassifier(), id="hmm"),
    pytest.param(
        lambda: HMMClassifier(covariance_type="full", n_states=3, n_iter=5), id="hmm-full"
    ),
    pytest.param(lambda: HMMClassifier(n_steps=None, features="joints+velocity"), id="hmm-raw-vel"),
]


@pytest.mark.parametrize("make", MODELS)
def test_held_out_subjects_are_recognised(make, recordings):
    result = cross_validate(make(), recordings, scheme="loso")
    assert result.n_folds == 3
    assert result.accuracy >= 0.95, result.per_label


@pytest.mark.parametrize("make", MODELS)
def test_rank_is_sorted_best_first_and_agrees_with_predict(make, recordings):
    model = make()
    train = [r for r in recordings if r.subject != "s0"]
    test = [r for r in recordings if r.subject == "s0"]
    assert model.fit(train) is model
    per_joint = 2 if model.features == "joints+velocity" else 1
    assert model.n_features_ == per_joint * (len(JOINT_NAMES) - 1)  # constant joint dropped
    predicted = model.predict(test)
    for rec, label in zip(test, predicted, strict=True):
        ranking = model.rank(rec)
        assert sorted(lab for lab, _ in ranking) == ["a", "b", "c"]
        scores = [score for _, score in ranking]
        smaller_is_better = isinstance(model, DTWNearestNeighbour)
        assert scores == sorted(scores, reverse=not smaller_is_better)
        assert ranking[0][0] == label


@pytest.mark.parametrize("make", MODELS)
def test_unfitted_model_raises(make, recordings):
    with pytest.raises(NotFittedError, match="fit"):
        make().predict(recordings[:2])
    with pytest.raises(NotFittedError):
        make().rank(recordings[0])


@pytest.mark.parametrize(
    "model",
    [
        HMMClassifier(n_states=1),
        HMMClassifier(n_states=8, n_steps=6),
        HMMClassifier(covariance_type="diagonal"),
        HMMClassifier(n_iter=0),
        HMMClassifier(min_covar=0.0),
        HMMClassifier(features="fingertips"),
        DTWNearestNeighbour(window=-0.1),
        DTWNearestNeighbour(n_steps=1),
        DTWNearestNeighbour(n_steps=20.5),
        DTWNearestNeighbour(features="angles"),
    ],
    ids=repr,
)
def test_bad_parameters_raise_at_fit(model, recordings):
    with pytest.raises(ParameterError):
        model.fit(recordings)


def test_parameters_are_stored_untouched_and_cloned():
    model = HMMClassifier(n_states="five", covariance_type="full")
    assert model.n_states == "five"
    assert model.clone().get_params() == model.get_params()
    assert "covariance_type='full'" in repr(model)


@pytest.mark.parametrize("make", MODELS)
def test_fit_rejects_a_single_label_and_non_recordings(make, recordings):
    with pytest.raises(ParameterError, match="at least 2 labels"):
        make().fit([r for r in recordings if r.label == "a"])
    with pytest.raises(ParameterError, match="not a Recording"):
        make().fit([recordings[0], "b.mcap"])
    with pytest.raises(ParameterError, match="no recordings"):
        make().fit([])


def test_hmm_is_deterministic_and_keeps_its_left_to_right_structure(recordings):
    train = [r for r in recordings if r.subject != "s1"]
    test = [r for r in recordings if r.subject == "s1"]
    first, second = HMMClassifier().fit(train), HMMClassifier().fit(train)
    assert first.predict(test) == second.predict(test)
    np.testing.assert_array_equal(first.log_likelihoods(test), second.log_likelihoods(test))
    for model in first.models_.values():
        allowed = np.eye(5, dtype=bool) | np.eye(5, k=1, dtype=bool)
        assert np.all(model.transmat_[~allowed] == 0.0)
        np.testing.assert_array_equal(model.startprob_, np.eye(5)[0])


def test_hmm_survives_a_joint_constant_within_one_label(recordings):
    still = [
        r.replace(q=np.where(np.arange(len(JOINT_NAMES)) == 0, 0.3, r.q)) if r.label == "a" else r
        for r in recordings
    ]
    model = HMMClassifier().fit({f"id{i}": r for i, r in enumerate(still)})
    scores = model.log_likelihoods(still)
    assert np.isfinite(scores).all()
    assert model.score(still) >= 0.95


@pytest.mark.parametrize("failure", ["raises", "nan", "not positive definite"])
def test_hmm_keeps_the_last_valid_iterate_when_em_degenerates(failure, recordings, monkeypatch):
    from hmmlearn.hmm import GaussianHMM

    real_fit, calls = GaussianHMM.fit, []

    def second_iteration_fails(self, X, lengths=None):
        calls.append(1)
        if len(calls) % 2 == 1:
            return real_fit(self, X, lengths)
        if failure == "raises":
            raise ValueError("'covars' must be symmetric, positive-definite")
        real_fit(self, X, lengths)
        if failure == "nan":
            self.means_ = np.full_like(self.means_, np.nan)
        else:
            self._covars_ = -np.abs(self._covars_)
        return self

    monkeypatch.setattr(GaussianHMM, "fit", second_iteration_fails)
    monkeypatch.setattr(HMMClassifier, "_vectorised", False)  # the hmmlearn path
    model = HMMClassifier().fit(recordings)
    assert model.em_iterations_ == {"a": 1, "b": 1, "c": 1}
    assert np.isfinite(model.log_likelihoods(recordings)).all()
    assert model.score(recordings) >= 0.95


@pytest.mark.parametrize("failure", ["nan", "not positive", "log space"])
def test_vectorised_hmm_keeps_the_last_valid_iterate(failure, recordings, monkeypatch):
    from studio.recognition.baselines import diag_hmm

    real_step, calls = diag_hmm._em_step, []
    real_scaled = diag_hmm._posteriors_scaled

    def second_iteration_fails(p, x, w):
        calls.append(1)
        new, ll = real_step(p, x, w)
        if len(calls) == 2 and failure == "nan":
            new.means[1] = np.nan  # label "b" only
        elif len(calls) == 2 and failure == "not positive":
            new.covars[1] = -np.abs(new.covars[1])
        return new, ll

    monkeypatch.setattr(diag_hmm, "_em_step", second_iteration_fails)
    if failure == "log space":  # an underflowing scale factor: the log recursion instead
        monkeypatch.setattr(diag_hmm, "_posteriors_scaled", lambda *a: None)
    model = HMMClassifier().fit(recordings)
    if failure == "log space":
        monkeypatch.setattr(diag_hmm, "_posteriors_scaled", real_scaled)
        reference = HMMClassifier().fit(recordings)
        assert model.em_iterations_ == reference.em_iterations_
    else:
        assert model.em_iterations_["b"] == 1 and model.em_iterations_["a"] > 1
    assert np.isfinite(model.log_likelihoods(recordings)).all()
    assert model.score(recordings) >= 0.95


@pytest.mark.parametrize("covariance_type", ["spherical", "tied"])
def test_hmm_other_covariance_types_fit_and_recognise(covariance_type, recordings):
    train = [r for r in recordings if r.subject != "s2"]
    test = [r for r in recordings if r.subject == "s2"]
    model = HMMClassifier(covariance_type=covariance_type, n_iter=5).fit(train)
    assert model.score(test) >= 0.9


def test_vectorised_hmm_and_parallel_folds_keep_the_predictions(recordings, monkeypatch):
    """The vectorised diagonal Baum-Welch and forked folds give hmmlearn's serial answer."""
    subset = recordings[::2]
    monkeypatch.setattr(HMMClassifier, "_vectorised", False)
    before = cross_validate(HMMClassifier(n_iter=8), subset, "loo", jobs=1)
    monkeypatch.setattr(HMMClassifier, "_vectorised", True)
    after = cross_validate(HMMClassifier(n_iter=8), subset, "loo", jobs=2)
    assert after.predicted == before.predicted
    slow = HMMClassifier(n_iter=8)
    slow._vectorised = False
    slow.fit(subset[1:])
    fast = HMMClassifier(n_iter=8).fit(subset[1:])
    assert fast.em_iterations_ == slow.em_iterations_
    for label, model in fast.models_.items():
        np.testing.assert_allclose(model.means_, slow.models_[label].means_, atol=1e-9)
        np.testing.assert_allclose(model.transmat_, slow.models_[label].transmat_, atol=1e-9)
    np.testing.assert_allclose(
        fast.log_likelihoods(subset[:3]), slow.log_likelihoods(subset[:3]), rtol=1e-9
    )
    dtw = [cross_validate(DTWNearestNeighbour(), subset, "loo", jobs=j).predicted for j in (1, 2)]
    assert dtw[0] == dtw[1]
