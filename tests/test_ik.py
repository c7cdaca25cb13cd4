"""Inverse kinematics per grasp and finger: TS (eq. 8-9) and the DLS reference."""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path

import numpy as np
import pytest

from studio.errors import NotFittedError, ParameterError, StudioError
from studio.hand.kinematics import HandKinematics
from studio.ik import (
    DLSInverseKinematics,
    IKResult,
    TipPolynomial,
    TSInverseKinematics,
    damped_pseudo_inverse,
)
from studio.ik._postures import principal_scores
from studio.primitives import GraspPrimitive
from studio.primitives.library import KinematicsCache
from studio.primitives.normalise import resample, step_times
from studio.recordings.dataset import load_dataset
from studio.spec import ModelSpec

DEMO = Path(__file__).resolve().parents[1] / "sessions" / "demo"
N_STEPS = 33
ROUND_TRIP_GRASPS = ("cylinder", "hammer", "precision_sphere", "small_plane")
# Tolerances of the round trip [m]. Measured with the defaults (eps = 0.1 mm), demo 0 held
# out: TS mean 0.03-0.05 mm, max 0.1-1.4 mm on these grasps; DLS every frame within eps.
TS_MEAN_TOL, TS_MAX_TOL = 1e-4, 2e-3
# Batched mode (defaults: 3 sweeps) from the primitive's q_model(t), demo 0 held out;
# measured: mean 0.10-0.13 mm, max 0.27-1.12 mm, from guesses 6.5-9.5 mm off on average.
BATCHED_MEAN_TOL, BATCHED_MAX_TOL = 2e-4, 2e-3


@pytest.fixture(scope="module")
def grasps() -> dict[str, list]:
    """Demo recordings by grasp label, in file order."""
    by_label: dict[str, list] = defaultdict(list)
    recordings = load_dataset(DEMO).recordings
    for key in sorted(recordings):
        by_label[recordings[key].label].append(recordings[key])
    return by_label


def held_out_problem(demos: list, held: int = 0):
    """(training postures, targets of the held-out demo, start, kinematics) for one grasp."""
    test, train = demos[held], demos[:held] + demos[held + 1 :]
    kinematics = HandKinematics(scale=test.hand_scale)
    q_train = np.concatenate([resample(r.t, r.q, N_STEPS) for r in train])
    q_test = resample(test.t, test.q, N_STEPS)
    start = np.mean([r.q[0] for r in train], axis=0)
    return q_train, q_test, kinematics.fingertips(q_test), start, kinematics


@pytest.fixture(scope="module")
def model_guesses(grasps) -> dict[str, np.ndarray]:
    """q_model(t) (33, 20) [rad] of a primitive fitted on each grasp's demos but demo 0."""
    cache, t = KinematicsCache(), step_times(N_STEPS)
    return {
        label: GraspPrimitive(label, ModelSpec(n_clusters=10, combine="mean"))
        .fit(grasps[label][1:], cache)
        .joint_angles(t)
        for label in ROUND_TRIP_GRASPS
    }


@pytest.fixture(scope="module")
def fitted_cylinder(grasps):
    q_train, q_test, targets, start, kinematics = held_out_problem(grasps["cylinder"])
    ts = TSInverseKinematics(kinematics=kinematics).fit(q_train)
    return ts, q_train, q_test, targets, start


# ---------------------------------------------------------------------------- round trip


@pytest.mark.parametrize("label", ROUND_TRIP_GRASPS)
def test_round_trip_ts_on_held_out_demo(grasps, label):
    q_train, q_test, targets, start, kinematics = held_out_problem(grasps[label])
    assert not any(
        np.array_equal(q_test, q_train[i : i + N_STEPS]) for i in range(0, len(q_train), N_STEPS)
    )
    result = TSInverseKinematics(kinematics=kinematics).fit(q_train).solve(targets, start)
    assert isinstance(result, IKResult)
    assert result.q.shape == (N_STEPS, 20) and result.tip_errors.shape == (5, N_STEPS)
    reached = kinematics.fingertips(result.q)
    errors = np.linalg.norm(reached - targets, axis=-1)
    np.testing.assert_allclose(errors, result.tip_errors, atol=1e-12)
    assert errors.mean() < TS_MEAN_TOL, f"{label}: mean {errors.mean() * 1e3:.3f} mm"
    assert errors.max() < TS_MAX_TOL, f"{label}: max {errors.max() * 1e3:.3f} mm"
    assert result.converged.mean() >= 0.7  # every finger within eps; measured 0.76 to 1.0


@pytest.mark.parametrize("label", ROUND_TRIP_GRASPS)
def test_round_trip_dls_reaches_every_frame(grasps, label):
    _, _, targets, start, kinematics = held_out_problem(grasps[label])
    dls = DLSInverseKinematics(kinematics=kinematics).fit()
    result = dls.solve(targets, start)
    errors = np.linalg.norm(kinematics.fingertips(result.q) - targets, axis=-1)
    assert result.converged.all()
    assert errors.max() < dls.eps


def test_joint_limits_and_step_budget_hold_for_unreachable_targets(fitted_cylinder):
    ts, _, _, targets, start = fitted_cylinder
    far = targets + np.array([0.0, 0.0, 0.2])  # 20 cm beyond every fingertip
    for solver in (ts, DLSInverseKinematics(kinematics=ts.kinematics_).fit()):
        result = solver.solve(far, start)
        assert np.all(result.q >= ts.lower_) and np.all(result.q <= ts.upper_)
        assert result.iterations.max() <= solver.max_steps
        assert not result.converged.any()


def test_targets_already_reached_need_no_steps(fitted_cylinder):
    ts, _, q_test, _, _ = fitted_cylinder
    q_fixed = q_test[10]
    targets = np.repeat(ts.kinematics_.fingertips(q_fixed)[:, None], 5, axis=1)
    result = ts.solve(targets, q_fixed)
    assert np.all(result.iterations == 0)
    np.testing.assert_array_equal(result.q, np.repeat(q_fixed[None], 5, axis=0))


def test_smaller_gain_converges_in_more_steps(fitted_cylinder):
    # e_(k+1) ~ (1 - K) e_k: K = 0.5 needs about twice the correction steps of K = 1
    ts, q_train, _, targets, start = fitted_cylinder
    fast = TSInverseKinematics(gain=1.0, kinematics=ts.kinematics_).fit(q_train)
    slow = TSInverseKinematics(gain=0.5, kinematics=ts.kinematics_).fit(q_train)
    fast_result, slow_result = fast.solve(targets, start), slow.solve(targets, start)
    assert slow_result.iterations.sum() > 1.3 * fast_result.iterations.sum()
    assert slow_result.mean_error < TS_MEAN_TOL


def test_solve_is_repeatable_bit_for_bit(grasps):
    q_train, _, targets, start, kinematics = held_out_problem(grasps["hammer"], held=3)
    runs = [
        TSInverseKinematics(kinematics=kinematics).fit(q_train).solve(targets, start)
        for _ in range(2)
    ]
    for name in ("q", "tip_errors", "iterations"):
        assert np.array_equal(getattr(runs[0], name), getattr(runs[1], name)), name
    dls = DLSInverseKinematics(kinematics=kinematics).fit()
    assert np.array_equal(dls.solve(targets, start).q, dls.solve(targets, start).q)


# ---------------------------------------------------------------------------- batched mode


@pytest.mark.parametrize("label", ROUND_TRIP_GRASPS)
def test_round_trip_ts_batched_from_primitive_guesses(grasps, model_guesses, label):
    q_train, _, targets, _, kinematics = held_out_problem(grasps[label])
    guesses = model_guesses[label]
    ts = TSInverseKinematics(kinematics=kinematics).fit(q_train)
    result = ts.solve(targets, guesses)  # mode "auto": per-frame guesses run batched
    assert result.q.shape == (N_STEPS, 20) and result.tip_errors.shape == (5, N_STEPS)
    errors = np.linalg.norm(kinematics.fingertips(result.q) - targets, axis=-1)
    np.testing.assert_allclose(errors, result.tip_errors, atol=1e-12)
    guess_errors = np.linalg.norm(kinematics.fingertips(guesses) - targets, axis=-1)
    assert guess_errors.mean() > 5e-3  # the guesses are far off: the solver does the work
    assert errors.mean() < BATCHED_MEAN_TOL, f"{label}: mean {errors.mean() * 1e3:.3f} mm"
    assert errors.max() < BATCHED_MAX_TOL, f"{label}: max {errors.max() * 1e3:.3f} mm"
    assert np.all(errors <= guess_errors)  # a chain keeps its best q: never worse
    assert result.iterations.max() <= ts.max_sweeps and result.max_steps == ts.max_sweeps
    assert np.all(result.q >= ts.lower_) and np.all(result.q <= ts.upper_)
    ts.mode = "batched"
    explicit = ts.solve(targets, guesses)
    assert np.array_equal(explicit.q, result.q)
    assert np.array_equal(explicit.iterations, result.iterations)


def test_batched_leaves_chains_within_eps_untouched(fitted_cylinder):
    ts, _, q_test, _, _ = fitted_cylinder
    guesses = np.clip(q_test, ts.lower_, ts.upper_)
    targets = ts.kinematics_.fingertips(guesses)  # every chain starts exactly on target
    moved = guesses.copy()
    moved[12:, :4] = np.clip(moved[12:, :4] + 0.05, ts.lower_[:4], ts.upper_[:4])  # index
    result = ts.solve(targets, moved)
    assert np.all(result.iterations[:12] == 0) and np.all(result.iterations[12:] >= 1)
    assert np.array_equal(result.q[:12], moved[:12])  # frames within eps: bit for bit
    assert np.array_equal(result.q[12:, 4:], moved[12:, 4:])  # the other four fingers
    assert not np.array_equal(result.q[12:, :4], moved[12:, :4])
    before = np.linalg.norm(ts.kinematics_.fingertips(moved)[0, 12:] - targets[0, 12:], axis=-1)
    assert np.all(result.tip_errors[0, 12:] < before)
    assert result.tip_errors[0, 12:].mean() < 0.2 * before.mean()
    assert np.all(result.tip_errors[1:] < 1e-12)


def test_batched_is_deterministic_and_frames_are_independent(grasps, model_guesses):
    q_train, _, targets, _, kinematics = held_out_problem(grasps["hammer"])
    guesses = model_guesses["hammer"]
    runs = [
        TSInverseKinematics(kinematics=kinematics).fit(q_train).solve(targets, guesses)
        for _ in range(2)
    ]
    for name in ("q", "tip_errors", "iterations"):
        assert np.array_equal(getattr(runs[0], name), getattr(runs[1], name)), name
    part = TSInverseKinematics(kinematics=kinematics).fit(q_train)
    frames = slice(7, 19)
    subset = part.solve(targets[:, frames], guesses[frames])
    np.testing.assert_allclose(subset.q, runs[0].q[frames], rtol=0, atol=1e-12)
    assert np.array_equal(subset.iterations, runs[0].iterations[frames])


def test_batched_budget_limits_and_gain(fitted_cylinder, model_guesses):
    ts, q_train, _, targets, _ = fitted_cylinder
    guesses = model_guesses["cylinder"]
    far = TSInverseKinematics(kinematics=ts.kinematics_, max_sweeps=5).fit(q_train)
    result = far.solve(targets + np.array([0.0, 0.0, 0.2]), guesses)
    assert np.all(result.q >= ts.lower_) and np.all(result.q <= ts.upper_)
    assert result.iterations.max() <= 5 and not result.converged.any()
    long = {
        gain: TSInverseKinematics(gain=gain, max_sweeps=40, kinematics=ts.kinematics_)
        .fit(q_train)
        .solve(targets, guesses)
        for gain in (1.0, 0.5)
    }
    assert long[0.5].iterations.sum() > 1.3 * long[1.0].iterations.sum()
    assert long[1.0].mean_error < TS_MEAN_TOL and long[0.5].mean_error < TS_MEAN_TOL
    general_m = TSInverseKinematics(m=1.6, kinematics=ts.kinematics_).fit(q_train)
    assert general_m.solve(targets, guesses).mean_error < BATCHED_MEAN_TOL


def test_batched_single_start_is_every_frames_guess(fitted_cylinder):
    ts, q_train, _, targets, start = fitted_cylinder
    batched = TSInverseKinematics(kinematics=ts.kinematics_, mode="batched").fit(q_train)
    one = batched.solve(targets, start)
    tiled = batched.solve(targets, np.tile(start, (N_STEPS, 1)))
    assert np.array_equal(one.q, tiled.q) and np.array_equal(one.iterations, tiled.iterations)
    # "auto" keeps a single start sequential, the more accurate from one start
    auto = ts.solve(targets, start)
    sequential = TSInverseKinematics(kinematics=ts.kinematics_, mode="sequential")
    assert np.array_equal(sequential.fit(q_train).solve(targets, start).q, auto.q)
    assert auto.mean_error < one.mean_error


def test_sequential_solvers_accept_per_frame_guesses(grasps, model_guesses):
    _, q_test, targets, _, kinematics = held_out_problem(grasps["small_plane"])
    guesses = model_guesses["small_plane"]
    dls = DLSInverseKinematics(kinematics=kinematics).fit()
    result = dls.solve(targets, guesses)  # each frame's loop starts from its own guess
    assert result.converged.all() and result.max_error < dls.eps
    exact = guesses.copy()
    exact[5] = np.clip(q_test[5], dls.lower_, dls.upper_)
    targets = targets.copy()
    targets[:, 5] = kinematics.fingertips(exact[5])
    for solver in (dls, TSInverseKinematics(kinematics=kinematics, mode="sequential")):
        solver.fit(np.repeat(exact, 2, axis=0))
        reached = solver.solve(targets, exact)
        assert reached.iterations[5] == 0 and np.array_equal(reached.q[5], exact[5])


# ---------------------------------------------------------------------------- clustering


def test_centres_are_sorted_and_deterministic(fitted_cylinder):
    ts, q_train, _, _, _ = fitted_cylinder
    assert ts.centers_.shape == (5, 3, 4)
    assert ts.jacobians_.shape == (5, 3, 3, 4) and ts.inverse_jacobians_.shape == (5, 3, 4, 3)
    # sorted along each finger's first principal axis of the fitted postures
    postures = q_train.reshape(-1, 5, 4).transpose(1, 0, 2)
    mean = postures.mean(axis=1, keepdims=True)
    scores = principal_scores(postures)  # (5, n): (q - mean) . axis
    for f in range(5):
        axis = np.linalg.lstsq(postures[f] - mean[f], scores[f], rcond=None)[0]
        centre_scores = (ts.centers_[f] - mean[f]) @ axis
        assert np.all(np.diff(centre_scores) > 0), f"finger {f}: {centre_scores}"
        assert scores[f].min() < centre_scores[0] and centre_scores[-1] < scores[f].max()
    again = TSInverseKinematics(kinematics=ts.kinematics_).fit(q_train)
    assert np.array_equal(again.centers_, ts.centers_)
    shuffled = q_train[np.random.default_rng(0).permutation(len(q_train))]
    permuted = TSInverseKinematics(kinematics=ts.kinematics_).fit(shuffled)
    np.testing.assert_allclose(permuted.centers_, ts.centers_, atol=1e-8)


def test_clustering_recovers_separated_postures():
    rng = np.random.default_rng(1)
    blobs = np.array([0.1, 0.6, 1.1])  # every joint of every finger at these angles [rad]
    q = np.concatenate([b + 0.01 * rng.standard_normal((40, 20)) for b in blobs[::-1]])
    ts = TSInverseKinematics(n_clusters=3).fit(q)
    np.testing.assert_allclose(
        ts.centers_, np.broadcast_to(blobs[None, :, None], (5, 3, 4)), atol=0.01
    )
    w = ts.memberships(np.full(20, 0.6))
    assert w.shape == (5, 3) and np.all(w[:, 1] > 0.99)
    np.testing.assert_allclose(ts.memberships(q[:7]).sum(axis=-1), 1.0)


def test_single_cluster_is_the_mean_posture(fitted_cylinder):
    ts, q_train, _, targets, start = fitted_cylinder
    one = TSInverseKinematics(n_clusters=1, kinematics=ts.kinematics_).fit(q_train)
    np.testing.assert_allclose(one.centers_[:, 0], q_train.mean(axis=0).reshape(5, 4))
    assert np.all(one.memberships(start) == 1.0)
    assert np.isfinite(one.solve(targets[:, :5], one.centers_[:, 0].reshape(-1)).tip_errors).all()


# ---------------------------------------------------------------------------- building blocks


def test_tip_polynomial_is_the_exact_forward_kinematics():
    kinematics = HandKinematics(scale=0.93)
    lower, upper = kinematics.spec.limits()
    q = np.random.default_rng(2).uniform(lower, upper, (50, 20))
    polynomial = TipPolynomial(kinematics)
    np.testing.assert_allclose(polynomial.positions(q), kinematics.fingertips(q), atol=1e-14)
    out, evaluate = np.empty((5, 3, 1)), polynomial.evaluator()
    evaluate(q[7], out)
    np.testing.assert_allclose(out[..., 0], kinematics.fingertips(q[7]), atol=1e-14)
    chains = q.reshape(50, 5, 4).transpose(1, 2, 0)  # (5, 4, n): the batched layout
    np.testing.assert_allclose(
        polynomial.chain_positions(chains), kinematics.fingertips(q).transpose(0, 2, 1), atol=1e-14
    )


def test_damped_pseudo_inverse():
    jacobians = np.random.default_rng(3).standard_normal((5, 2, 3, 4)) * 0.05
    np.testing.assert_allclose(damped_pseudo_inverse(jacobians, 0.0), np.linalg.pinv(jacobians))
    j = jacobians[1, 0]
    expected = j.T @ np.linalg.inv(j @ j.T + 0.01**2 * np.eye(3))
    np.testing.assert_allclose(damped_pseudo_inverse(jacobians, 0.01)[1, 0], expected, rtol=1e-10)


# ---------------------------------------------------------------------------- errors


@pytest.mark.parametrize("solver", [TSInverseKinematics(), DLSInverseKinematics()])
def test_unfitted_solvers_refuse(solver):
    with pytest.raises(NotFittedError, match="fit"):
        solver.solve(np.zeros((5, 3, 3)), np.zeros(20))
    with pytest.raises(NotFittedError):
        solver.predict(np.zeros((5, 3, 3)), np.zeros(20))


def test_unfitted_memberships_refuse():
    with pytest.raises(NotFittedError):
        TSInverseKinematics().memberships(np.zeros(20))


@pytest.mark.parametrize(
    ("params", "message"),
    [
        ({"n_clusters": 0}, "n_clusters must be >= 1"),
        ({"n_clusters": 2.5}, "n_clusters must be an integer"),
        ({"n_clusters": True}, "n_clusters must be an integer"),
        ({"m": 1.0}, r"m must lie in \(1, inf\)"),
        ({"gain": 0.0}, r"gain must lie in \(0, 2\)"),
        ({"gain": -1.0}, r"gain must lie in \(0, 2\)"),
        ({"gain": 2.0}, r"gain must lie in \(0, 2\)"),
        ({"eps": 0.0}, r"eps must lie in \(0, inf\) \[m\]"),
        ({"eps": float("nan")}, "eps must be a finite real number"),
        ({"max_steps": 0}, "max_steps must be >= 1"),
        ({"damping": -0.1}, "damping must lie in"),
        ({"undo_worsening_steps": "yes"}, "undo_worsening_steps must be True or False"),
        ({"mode": "fast"}, "mode must be one of 'auto', 'sequential', 'batched'"),
        ({"max_sweeps": 0}, "max_sweeps must be >= 1"),
        ({"kinematics": "hand"}, "kinematics must be a HandKinematics"),
    ],
)
def test_bad_hyperparameters_are_reported_at_fit(params, message):
    q = np.random.default_rng(4).uniform(0.0, 0.5, (20, 20))
    with pytest.raises(ParameterError, match=message) as info:
        TSInverseKinematics(**params).fit(q)
    assert isinstance(info.value, StudioError)


@pytest.mark.parametrize(
    ("q_samples", "message"),
    [
        (np.zeros((10, 19)), r"q_samples must have shape \(n, 20\)"),
        (np.zeros(20), r"q_samples must have shape \(n, 20\)"),
        (np.full((10, 20), np.nan), "q_samples must be finite"),
        (np.zeros((2, 20)), "n_clusters=3 needs at least 3"),
        ("abc", "q_samples must be a numeric array"),
    ],
)
def test_bad_samples(q_samples, message):
    with pytest.raises(ParameterError, match=message):
        TSInverseKinematics().fit(q_samples)


@pytest.mark.parametrize(
    ("targets", "q0", "message"),
    [
        (np.zeros((4, 3, 3)), np.zeros(20), r"x_targets must have shape \(5, n, 3\)"),
        (np.zeros((5, 3, 2)), np.zeros(20), r"x_targets must have shape \(5, n, 3\)"),
        (np.zeros((5, 3)), np.zeros(20), r"x_targets must have shape \(5, n, 3\)"),
        (np.zeros((5, 0, 3)), np.zeros(20), "n >= 1"),
        (np.full((5, 3, 3), np.inf), np.zeros(20), "x_targets must be finite"),
        (np.zeros((5, 3, 3)), np.zeros(19), r"q0 must have shape \(20,\)"),
        (np.zeros((5, 3, 3)), np.zeros((1, 20)), r"q0 must have shape \(20,\)"),
        (np.zeros((5, 3, 3)), np.zeros((4, 20)), r"\(n, 20\) = \(3, 20\)"),
    ],
)
def test_bad_solve_arguments(fitted_cylinder, targets, q0, message):
    ts = fitted_cylinder[0]
    for solver in (ts, DLSInverseKinematics(kinematics=ts.kinematics_).fit()):
        with pytest.raises(ParameterError, match=message):
            solver.solve(targets, q0)


def test_solve_time_parameters_are_checked_again(fitted_cylinder):
    ts, q_train, _, targets, start = fitted_cylinder
    fitted = TSInverseKinematics(kinematics=ts.kinematics_).fit(q_train)
    fitted.gain = 3.0
    with pytest.raises(ParameterError, match="gain"):
        fitted.solve(targets, start)
    dls = DLSInverseKinematics(damping=-1.0)
    with pytest.raises(ParameterError, match="damping"):
        dls.fit()
