"""Benchmark: TS inverse kinematics (eq. 8-9) against damped least squares on Pinocchio.

Run from the repo root: ``.venv/bin/python benchmarks/bench_ik.py [DATASET]`` (default
sessions/demo; about half a minute).

Per grasp (all grasps of the dataset) the first demonstration (file order) is held out. On
the other demonstrations (each resampled to 33 steps) are fitted: the TS IK
(``TSInverseKinematics``, defaults) and a grasp primitive
(``GraspPrimitive(label, ModelSpec(n_clusters=10, combine="mean"))``) whose joint-angle
model q_model(t),
t = 1..33, gives every frame an initial guess. Two sets of targets, on a hand of the
held-out demonstration's scale (which every solver uses):

- ``held-out``: the held-out demonstration's fingertips at 33 steps (FK of its joint angles);
- ``replay``: the primitive's fingertip model prim.fingertips(t) (the replay use case; the
  model is fitted on hands of several scales, so some of its targets are slightly out of
  reach of this hand, for every solver).

Solvers, all with the same eps, joint-limit clipping and undo of worsening steps:

- ``TS batched``: all 33 frames x 5 fingers corrected at once from the per-frame guesses
  q_model(t), at most ``max_sweeps`` (default 3) steps per frame;
- ``TS seq``: the sequential TS loop from one start (the training demos' mean first
  posture), each frame from the previous solution, at most ``max_steps`` = 20 per frame;
- ``DLS seq``: the reference, frame after frame from the same start (each frame from the
  previous solution, as a per-step-Jacobian IK runs), at most 20 steps per frame;
- ``DLS guess``: the reference given the same per-frame guesses q_model(t) as TS batched,
  each frame's loop starting from its own guess, at most 20 steps per frame.

Times are the best of several interleaved repeats of a whole solve (33 frames, whole hand;
the machine may be shared), divided by 33; they exclude fitting and exclude evaluating
q_model(t) (reported separately; DLS guess gets the same guesses). Ratios are DLS time per
frame over TS time per frame (TS b: batched, TS s: sequential).

The target (1 mm mean error, >= 5x faster per frame than the reference at that accuracy)
is checked three ways, from lenient to strict: against DLS with the same per-frame guesses
at the same eps (the like-for-like protocol); against the faster of the two DLS runs at the
same eps; and against the cheapest DLS run of the eps table (any eps, either start) whose
mean error is at most TS batched's. A DLS batched like TS is printed for information.
"""

from __future__ import annotations

import sys
import time
from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from studio.hand.kinematics import HandKinematics
from studio.ik import DLSInverseKinematics, TipPolynomial, TSInverseKinematics
from studio.ik._batched import track_batched
from studio.ik._checks import check_start, check_targets
from studio.ik.dls import _PinocchioIteration
from studio.primitives import GraspPrimitive
from studio.primitives.library import KinematicsCache
from studio.primitives.normalise import resample, step_times
from studio.recordings.dataset import load_dataset
from studio.spec import ModelSpec

N_STEPS = 33
REPEATS = 11
TARGET_MEAN_ERROR = 1e-3  # [m]
TARGET_SPEED_RATIO = 5.0
PRIMITIVE_SPEC = ModelSpec(n_clusters=10, combine="mean")
EPS_LIST = (1e-4, 2e-4, 3e-4, 5e-4, 1e-3, 2e-3)  # [m]; the first is the solvers' default
SOLVERS = ("TS batched", "TS seq", "DLS seq", "DLS guess")
DEFAULT_SWEEPS = TSInverseKinematics().max_sweeps


@dataclass
class Problem:
    label: str
    q_train: np.ndarray  # (n, 20) [rad]
    kinematics: HandKinematics
    targets: dict  # "held-out" / "replay" -> (5, 33, 3) [m]
    start: np.ndarray  # (20,) [rad]
    guesses: np.ndarray  # q_model(t), (33, 20) [rad]
    guess_seconds: float  # one evaluation of q_model(t) at the 33 steps


def grasp_problems(dataset: str) -> list[Problem]:
    """One :class:`Problem` per grasp, demo 0 held out."""
    recordings = load_dataset(Path(dataset)).recordings
    by_label: dict[str, list] = defaultdict(list)
    for key in sorted(recordings):
        by_label[recordings[key].label].append(recordings[key])
    cache, t = KinematicsCache(), step_times(N_STEPS)
    problems = []
    for label, demos in sorted(by_label.items()):
        test, train = demos[0], demos[1:]
        kinematics = HandKinematics(scale=test.hand_scale)
        q_train = np.concatenate([resample(r.t, r.q, N_STEPS) for r in train])
        primitive = GraspPrimitive(label, PRIMITIVE_SPEC).fit(train, cache)
        guesses = primitive.joint_angles(t)
        guess_seconds = min(_seconds(lambda p=primitive: p.joint_angles(t)) for _ in range(20))
        targets = {
            "held-out": kinematics.fingertips(resample(test.t, test.q, N_STEPS)),
            "replay": primitive.fingertips(t),
        }
        start = np.mean([r.q[0] for r in train], axis=0)
        problems.append(Problem(label, q_train, kinematics, targets, start, guesses, guess_seconds))
    return problems


def _seconds(call) -> float:
    t0 = time.perf_counter()
    call()
    return time.perf_counter() - t0


def best_times(calls: dict, repeats: int = REPEATS) -> dict:
    """Best wall time [s] of each zero-argument call, repeats interleaved."""
    best = dict.fromkeys(calls, np.inf)
    for _ in range(repeats):
        for name, call in calls.items():
            best[name] = min(best[name], _seconds(call))
    return best


def make_solvers(problem: Problem, eps: float = 1e-4, **ts_params) -> dict:
    """name -> (solver, q0) of the four compared solvers (see the module docstring)."""
    kinematics = problem.kinematics
    batched = TSInverseKinematics(eps=eps, kinematics=kinematics, mode="batched", **ts_params)
    sequential = TSInverseKinematics(eps=eps, kinematics=kinematics, mode="sequential")
    dls = DLSInverseKinematics(eps=eps, kinematics=kinematics).fit()
    return {
        "TS batched": (batched.fit(problem.q_train), problem.guesses),
        "TS seq": (sequential.fit(problem.q_train), problem.start),
        "DLS seq": (dls, problem.start),
        "DLS guess": (dls, problem.guesses),
    }


class Totals:
    """Errors, steps and times of several solvers over the grasps."""

    def __init__(self) -> None:
        self.errors: dict[str, list] = defaultdict(list)
        self.steps: dict[str, int] = defaultdict(int)
        self.seconds: dict[str, float] = defaultdict(float)
        self.frames = 0

    def add(self, name: str, result, seconds: float) -> None:
        self.errors[name].append(result.tip_errors)
        self.steps[name] += int(result.iterations.sum())
        self.seconds[name] += seconds

    def mean(self, name: str) -> float:
        return float(np.concatenate(self.errors[name], axis=1).mean())

    def max(self, name: str) -> float:
        return float(np.concatenate(self.errors[name], axis=1).max())

    def per_frame(self, name: str) -> float:
        return self.seconds[name] / self.frames

    def steps_per_frame(self, name: str) -> float:
        return self.steps[name] / self.frames


def _cells(mean: float, max_: float, per_frame: float) -> str:
    return f" {mean * 1e3:6.3f} {max_ * 1e3:6.3f} {per_frame * 1e3:7.4f} |"


def main_table(problems: list[Problem], which: str) -> Totals:
    """Per-grasp table of the four solvers at the defaults, for one target set."""
    print(f"targets: {which}; eps = 0.10 mm; errors [mm], time per frame, whole hand [ms]")
    head = f"{'grasp':21s}|" + "".join(f" {name:>21s} |" for name in SOLVERS)
    print(head + "  DLS seq/TS b  DLS guess/TS b  DLS seq/TS s")
    units = f" {'mean':>6s} {'max':>6s} {'ms/fr':>7s} |"
    print(f"{'':21s}|" + units * len(SOLVERS))
    totals = Totals()
    for problem in problems:
        solvers = make_solvers(problem)
        targets = problem.targets[which]
        calls = {
            name: (lambda s=solver, q0=q0, x=targets: s.solve(x, q0))
            for name, (solver, q0) in solvers.items()
        }
        seconds = best_times(calls)
        row = f"{problem.label:21s}|"
        for name, (solver, q0) in solvers.items():
            result = solver.solve(targets, q0)
            totals.add(name, result, seconds[name])
            row += _cells(result.mean_error, result.max_error, seconds[name] / N_STEPS)
        ratios = (
            seconds["DLS seq"] / seconds["TS batched"],
            seconds["DLS guess"] / seconds["TS batched"],
            seconds["DLS seq"] / seconds["TS seq"],
        )
        print(row + f"  {ratios[0]:11.2f}  {ratios[1]:14.2f}  {ratios[2]:12.2f}")
        totals.frames += N_STEPS
    row = f"{'OVERALL':21s}|"
    for name in SOLVERS:
        row += _cells(totals.mean(name), totals.max(name), totals.per_frame(name))
    ratio_seq = totals.per_frame("DLS seq") / totals.per_frame("TS batched")
    ratio_guess = totals.per_frame("DLS guess") / totals.per_frame("TS batched")
    ratio_ts_seq = totals.per_frame("DLS seq") / totals.per_frame("TS seq")
    print(row + f"  {ratio_seq:11.2f}  {ratio_guess:14.2f}  {ratio_ts_seq:12.2f}")
    print(
        f"{'steps per frame':21s}|"
        + "".join(f" {totals.steps_per_frame(n):21.2f} |" for n in SOLVERS)
    )
    return totals


def eps_table(problems: list[Problem], which: str) -> dict:
    """Overall errors and times of TS batched and both DLS runs at several tolerances."""
    names = ("TS batched", "DLS seq", "DLS guess")
    print(f"targets: {which}; overall over all grasps; errors [mm], time per frame [ms]")
    print(f"{'eps [mm]':>8s} |" + "".join(f" {name:>21s} |" for name in names) + "  DLS seq/TS b")
    runs = {}
    for eps in EPS_LIST:
        totals = Totals()
        for problem in problems:
            solvers = {k: v for k, v in make_solvers(problem, eps).items() if k in names}
            targets = problem.targets[which]
            calls = {
                name: (lambda s=solver, q0=q0, x=targets: s.solve(x, q0))
                for name, (solver, q0) in solvers.items()
            }
            seconds = best_times(calls, 7)
            for name, (solver, q0) in solvers.items():
                totals.add(name, solver.solve(targets, q0), seconds[name])
            totals.frames += N_STEPS
        runs[eps] = totals
        row = f"{eps * 1e3:8.2f} |"
        for name in names:
            row += _cells(totals.mean(name), totals.max(name), totals.per_frame(name))
        print(row + f"  {totals.per_frame('DLS seq') / totals.per_frame('TS batched'):11.2f}")
    return runs


def accuracy_matched(runs: dict, mean_error: float) -> tuple[float, float, str, float]:
    """The cheapest DLS run (any eps of ``runs``, either start) at least as accurate on average.

    Returns:
        (time per frame [s], its eps [m], its name, its mean error [m]).
    """
    candidates = [
        (run.per_frame(name), eps, name, run.mean(name))
        for eps, run in runs.items()
        for name in ("DLS seq", "DLS guess")
        if run.mean(name) <= mean_error
    ]
    return min(candidates)


def verdict(which: str, totals: Totals, runs: dict, guess_per_frame: float) -> None:
    """The issue's target, read three ways, for one target set."""
    ts_mean, ts_time = totals.mean("TS batched"), totals.per_frame("TS batched")
    fastest = min(("DLS seq", "DLS guess"), key=totals.per_frame)
    seconds, eps, name, mean = accuracy_matched(runs, ts_mean)
    ok = ts_mean < TARGET_MEAN_ERROR
    print(
        f"target ({which}): TS batched mean error {ts_mean * 1e3:.3f} mm "
        f"({'<' if ok else '>='} {TARGET_MEAN_ERROR * 1e3:.0f} mm: {'met' if ok else 'NOT met'})"
    )
    for text, ratio in (
        (
            "vs DLS guess (same per-frame guesses), same eps 0.10 mm",
            totals.per_frame("DLS guess") / ts_time,
        ),
        (f"vs the faster DLS ({fastest}), same eps 0.10 mm", totals.per_frame(fastest) / ts_time),
        (
            f"  same, TS time plus q_model(t) ({guess_per_frame * 1e3:.4f} ms/fr)",
            totals.per_frame(fastest) / (ts_time + guess_per_frame),
        ),
        (
            f"vs the cheapest DLS at least as accurate on average ({name}, eps "
            f"{eps * 1e3:.1f} mm, mean {mean * 1e3:.3f} mm)",
            seconds / ts_time,
        ),
    ):
        status = "met" if ratio >= TARGET_SPEED_RATIO else "NOT met"
        print(f"  speed {text}: {ratio:.2f}x ({status})")


def variants_table(problems: list[Problem], runs: dict) -> None:
    """Overall accuracy and speed of TS batched variants, held-out targets, eps 0.1 mm.

    Each variant is timed interleaved with DLS seq (eps 0.1 mm); "matched" is the cheapest
    DLS run of the eps table (held-out) at least as accurate on average as the variant.
    """
    variants = {
        f"default (c=3, K=1, damping 0.01, {DEFAULT_SWEEPS} sweeps)": ({}, "guesses"),
        "max_sweeps = 2": ({"max_sweeps": 2}, "guesses"),
        "max_sweeps = 4": ({"max_sweeps": 4}, "guesses"),
        "max_sweeps = 6": ({"max_sweeps": 6}, "guesses"),
        "max_sweeps = 20": ({"max_sweeps": 20}, "guesses"),
        "gain K = 1.2": ({"gain": 1.2}, "guesses"),
        "gain K = 1.2, max_sweeps = 4": ({"gain": 1.2, "max_sweeps": 4}, "guesses"),
        "damping 0.005": ({"damping": 0.005}, "guesses"),
        "n_clusters = 5": ({"n_clusters": 5}, "guesses"),
        "no undo of worsening steps": ({"undo_worsening_steps": False}, "guesses"),
        "one shared start (q0 for every frame)": ({}, "start"),
    }
    print(
        "TS batched variants, eps 0.10 mm; errors [mm] (held-out targets; replay: mean only), "
        "times [ms/frame] on held-out targets"
    )
    print(
        f"{'variant':42s} {'mean':>6s} {'max':>6s} {'conv.':>6s} {'st/fr':>5s} {'replay':>6s}"
        f" {'ms/fr':>7s} | {'DLS seq':>7s} {'ratio':>5s} | {'matched':>7s} {'ratio':>5s}"
    )
    for name, (params, guess) in variants.items():
        totals = Totals()
        converged, replay = [], []
        for problem in problems:
            solver = TSInverseKinematics(kinematics=problem.kinematics, mode="batched", **params)
            solver.fit(problem.q_train)
            dls = DLSInverseKinematics(kinematics=problem.kinematics).fit()
            targets = problem.targets["held-out"]
            q0 = problem.guesses if guess == "guesses" else problem.start
            seconds = best_times(
                {
                    "ts": lambda s=solver, q0=q0, x=targets: s.solve(x, q0),
                    "dls": lambda d=dls, x=targets, q0=problem.start: d.solve(x, q0),
                },
                7,
            )
            result = solver.solve(targets, q0)
            totals.add("ts", result, seconds["ts"])
            totals.add("dls", dls.solve(targets, problem.start), seconds["dls"])
            totals.frames += N_STEPS
            converged.append(result.converged)
            replay.append(solver.solve(problem.targets["replay"], q0).tip_errors)
        ts_time, dls_time = totals.per_frame("ts"), totals.per_frame("dls")
        matched = accuracy_matched(runs, totals.mean("ts"))[0]
        print(
            f"{name:42s} {totals.mean('ts') * 1e3:6.3f} {totals.max('ts') * 1e3:6.3f} "
            f"{np.concatenate(converged).mean():6.1%} {totals.steps_per_frame('ts'):5.2f} "
            f"{np.concatenate(replay, axis=1).mean() * 1e3:6.3f} {ts_time * 1e3:7.4f} | "
            f"{dls_time * 1e3:7.4f} {dls_time / ts_time:5.2f} | "
            f"{matched * 1e3:7.4f} {matched / ts_time:5.2f}"
        )


class _DLSBatched:
    """For information only: damped least squares batched like TS (not the reference).

    The tip Jacobian of every chain from the derivative of the tip polynomial (exact, the
    same as Pinocchio's), dq = J^T (J J^T + lambda^2 I)^-1 u by one batched 3x3 solve, in
    the batched loop of the TS solver, from the same guesses. Plain numpy, less tuned than
    the TS model (allocates its temporaries). Shows how much of TS batched's speed comes
    from the batching rather than from avoiding Jacobians.
    """

    def __init__(self, polynomial: TipPolynomial, damping: float, n_frames: int) -> None:
        self._fk = polynomial.chain_evaluator(n_frames)
        self._proximal_major = polynomial.coefficients.reshape(5, 27, 9)
        self._damping_sq = damping**2 * np.eye(3)

    def tips(self, q: np.ndarray, out: np.ndarray) -> None:
        self._fk(q, out)

    def step(self, q: np.ndarray, u: np.ndarray, out: np.ndarray) -> None:
        n = q.shape[-1]
        basis = np.zeros((5, 4, 3, n))  # (1, sin, cos) per joint
        slope = np.zeros((5, 4, 3, n))  # its derivative (0, cos, -sin)
        basis[:, :, 0] = 1.0
        np.sin(q, out=basis[:, :, 1])
        np.cos(q, out=basis[:, :, 2])
        slope[:, :, 1] = basis[:, :, 2]
        np.negative(basis[:, :, 1], out=slope[:, :, 2])

        def outer(a, b):  # (5, 3, n) x (5, 3, n) -> (5, 1, 9, n)
            return (a[:, :, None, :] * b[:, None, :, :]).reshape(5, 1, 9, n)

        def contract(distal, proximal):  # sum_ab proximal_ab (C_ab distal) -> (5, 3, n)
            partial = np.matmul(self._proximal_major, distal.reshape(5, 9, n))
            return (partial.reshape(5, 3, 9, n) * proximal).sum(axis=2)

        distal = outer(basis[:, 2], basis[:, 3])
        proximal = outer(basis[:, 0], basis[:, 1])
        jacobian = np.stack(
            [
                contract(distal, outer(slope[:, 0], basis[:, 1])),
                contract(distal, outer(basis[:, 0], slope[:, 1])),
                contract(outer(slope[:, 2], basis[:, 3]), proximal),
                contract(outer(basis[:, 2], slope[:, 3]), proximal),
            ],
            axis=-1,
        ).transpose(0, 2, 1, 3)  # (5, n, 3, 4)
        gram = jacobian @ jacobian.swapaxes(-1, -2) + self._damping_sq
        y = np.linalg.solve(gram, u.transpose(0, 2, 1)[..., None])
        out[...] = (jacobian.swapaxes(-1, -2) @ y)[..., 0].transpose(0, 2, 1)


def batched_dls_info(problems: list[Problem], max_sweeps: int = DEFAULT_SWEEPS) -> None:
    """Overall accuracy and time of the informational batched DLS (held-out targets)."""
    errors, seconds, steps = [], 0.0, 0
    for problem in problems:
        dls = DLSInverseKinematics(kinematics=problem.kinematics).fit()
        polynomial = TipPolynomial(problem.kinematics)
        targets = problem.targets["held-out"]

        def solve(problem=problem, dls=dls, polynomial=polynomial, targets=targets):
            x = check_targets(targets)
            guesses = check_start(problem.guesses, dls.lower_, dls.upper_, N_STEPS)
            model = _DLSBatched(polynomial, dls.damping, N_STEPS)
            return track_batched(
                model,
                x,
                guesses,
                gain=1.0,
                eps=dls.eps,
                max_sweeps=max_sweeps,
                lower=dls.lower_,
                upper=dls.upper_,
                undo_worsening_steps=True,
            )

        result = solve()
        errors.append(result.tip_errors)
        steps += result.iterations.sum()
        seconds += best_times({"dls": solve}, 7)["dls"]
    e = np.concatenate(errors, axis=1)
    frames = N_STEPS * len(problems)
    print(
        f"for information, DLS batched like TS (analytic J, same guesses, {max_sweeps} sweeps, "
        f"eps 0.10 mm; not the reference): mean {e.mean() * 1e3:.3f} mm, max "
        f"{e.max() * 1e3:.3f} mm, {steps / frames:.2f} steps/fr, {seconds / frames * 1e3:.4f} ms/fr"
    )


def best_call(fn, n: int = 3000, repeats: int = 5) -> float:
    """Best mean time [s] of one call of ``fn``."""
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(n):
            fn()
        best = min(best, (time.perf_counter() - t0) / n)
    return best


def fk_costs(kinematics: HandKinematics) -> None:
    """Cost of the forward kinematics f(q) by the candidate evaluations."""
    q, out = np.full(20, 0.4), np.empty((5, 3, 1))
    polynomial = TipPolynomial(kinematics)
    single = polynomial.evaluator()
    pinocchio = _PinocchioIteration(kinematics, 1e-3)  # the DLS solver's f(q) with J(q)
    pinocchio.bind(q)
    q_many = np.full((N_STEPS, 20), 0.4)
    chains, chain_out = np.full((5, 4, N_STEPS), 0.4), np.empty((5, 3, N_STEPS))
    chain = polynomial.chain_evaluator(N_STEPS)
    candidates = {
        "HandKinematics.fingertips (batched numpy), n = 1": lambda: kinematics.fingertips(q),
        "tip polynomial, preallocated (TS seq), n = 1": lambda: single(q, out),
        "Pinocchio pass with Jacobians (DLS), n = 1": lambda: pinocchio.tips(out),
        f"HandKinematics.fingertips, n = {N_STEPS}": lambda: kinematics.fingertips(q_many),
        f"TipPolynomial.positions, n = {N_STEPS}": lambda: polynomial.positions(q_many),
        f"chain evaluator (TS batched), n = {N_STEPS}": lambda: chain(chains, chain_out),
    }
    print("forward kinematics f(q) of the whole hand (best mean of 3000 calls):")
    for name, call in candidates.items():
        print(f"  {name:52s} {best_call(call) * 1e6:7.1f} us")


def target_level_table(problems: list[Problem]) -> None:
    """The issue's target read at its own accuracy level: the fastest TS setting within 1 mm
    mean error against the fastest DLS setting at least as accurate (both over all grasps)."""
    ts_settings = {f"TS batched, {k} sweep(s)": {"max_sweeps": k} for k in (1, 2, 3)}
    dls_eps = (1e-3, 2e-3, 3e-3, 4e-3)
    for which in ("held-out", "replay"):
        rows = []
        for name, params in ts_settings.items():
            err, sec = [], 0.0
            for p in problems:
                ts = TSInverseKinematics(kinematics=p.kinematics, mode="batched", **params).fit(
                    p.q_train
                )
                x = p.targets[which]
                err.append(ts.solve(x, p.guesses).tip_errors.mean())
                sec += best_times({"ts": lambda ts=ts, x=x, p=p: ts.solve(x, p.guesses)}, 7)["ts"]
            rows.append(("TS", name, float(np.mean(err)), sec / (N_STEPS * len(problems))))
        for eps in dls_eps:
            err, sec = [], 0.0
            for p in problems:
                dls = DLSInverseKinematics(eps=eps, kinematics=p.kinematics).fit()
                x = p.targets[which]
                err.append(dls.solve(x, p.start).tip_errors.mean())
                sec += best_times({"dls": lambda d=dls, x=x, p=p: d.solve(x, p.start)}, 5)["dls"]
            rows.append(
                (
                    "DLS",
                    f"DLS seq, eps {eps * 1e3:.0f} mm",
                    float(np.mean(err)),
                    sec / (N_STEPS * len(problems)),
                )
            )
        print(f"targets: {which}; at the target's accuracy level (mean error <= 1 mm)")
        for _, name, err, per_frame in rows:
            print(f"  {name:28s} mean {err * 1e3:6.3f} mm  {per_frame * 1e3:7.4f} ms/frame")
        ts_ok = [r for r in rows if r[0] == "TS" and r[2] <= TARGET_MEAN_ERROR]
        fastest_ts = min(ts_ok, key=lambda r: r[3])
        dls_ok = [r for r in rows if r[0] == "DLS" and r[2] <= max(fastest_ts[2], 0.0)]
        if not dls_ok:
            dls_ok = [min((r for r in rows if r[0] == "DLS"), key=lambda r: r[2])]
        fastest_dls = min(dls_ok, key=lambda r: r[3])
        ratio = fastest_dls[3] / fastest_ts[3]
        verdict_word = "met" if ratio >= TARGET_SPEED_RATIO else "NOT met"
        print(
            f"  fastest TS within 1 mm: {fastest_ts[1]} ({fastest_ts[2] * 1e3:.3f} mm); "
            f"fastest DLS at least as accurate: {fastest_dls[1]} "
            f"({fastest_dls[2] * 1e3:.3f} mm): {ratio:.2f}x ({verdict_word})"
        )


def main(dataset: str = "sessions/demo") -> None:
    problems = grasp_problems(dataset)
    guess_per_frame = sum(p.guess_seconds for p in problems) / (N_STEPS * len(problems))
    print(f"dataset {dataset}: {len(problems)} grasps, 1 held-out demo each, {N_STEPS} steps")
    print(
        f"settings: TS c = 3, m = 2, K = 1, damping 0.01 m/rad, batched max_sweeps = "
        f"{DEFAULT_SWEEPS}, "
        "sequential max_steps = 20; DLS damping 1e-3 m/rad, max_steps = 20"
    )
    for which in ("held-out", "replay"):
        errors = [
            np.linalg.norm(p.kinematics.fingertips(p.guesses) - p.targets[which], axis=-1)
            for p in problems
        ]
        e = np.concatenate(errors, axis=1)
        print(
            f"initial guesses q_model(t) vs {which} targets: mean {e.mean() * 1e3:.2f} mm, "
            f"max {e.max() * 1e3:.2f} mm"
        )
    print(f"q_model(t) evaluation: {guess_per_frame * 1e3:.4f} ms per frame (not in the times)\n")
    results = {}
    for which in ("held-out", "replay"):
        totals = main_table(problems, which)
        print()
        runs = eps_table(problems, which)
        print()
        results[which] = (totals, runs)
    for which, (totals, runs) in results.items():
        verdict(which, totals, runs, guess_per_frame)
    print()
    variants_table(problems, results["held-out"][1])
    print()
    batched_dls_info(problems)
    print()
    target_level_table(problems)
    print()
    fk_costs(problems[0].kinematics)


if __name__ == "__main__":
    main(*sys.argv[1:])
