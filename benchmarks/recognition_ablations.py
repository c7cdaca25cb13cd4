"""Recognition ideas measured and not kept: per-recording normalisations and time axes.

Run: ``.venv/bin/python benchmarks/recognition_ablations.py``

Each variant changes the 33-step joint angles (R, 33, 20) [rad] of every recording, on its
own (nothing is learnt from other recordings), before a 1-nearest-neighbour (L1 on
coordinates standardised over the training recordings) on the same held-out splits as
``benchmarks/tune_defaults.py`` (demo leave one out, NinaPro 5-fold, reach-to-grasp leave
one subject out). Printed: the mean per-grasp rate [%] per dataset. Then 1-NN between the
joint-angle centre matrices with and without dynamic time warping of their c clusters.
Also the reach-to-grasp
within-wearer figure: the same 1-NN, L1 on the raw joint-angle centres (c = 10), each trial
against the other trials of its own wearer only.
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import numpy as np
from scipy.spatial.distance import cdist

from studio.primitives.library import KinematicsCache
from studio.primitives.normalise import normalised_demo, resample
from studio.recognition.baselines.dtw import dtw_distances
from studio.recognition.centres import centre_matrices, feature_blocks
from studio.recognition.splits import make_splits
from studio.recognition.tuning import mean_rate
from studio.spec import ModelSpec
from studio.workspace import Workspace

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).resolve().parent))
START = 3
"""Steps of the 33 that make the starting posture (about the first 10 % of the time)."""


def nearest_rate(x: np.ndarray, labels: np.ndarray, splits) -> float:
    """Held-out mean per-grasp rate of 1-NN (L1, standardised over each training set)."""
    flat = x.reshape(len(x), -1)
    predicted = np.empty(len(labels), dtype=object)
    for train, test in splits:
        std = flat[train].std(axis=0)
        keep = std > 1e-12
        a, b = flat[train][:, keep] / std[keep], flat[test][:, keep] / std[keep]
        predicted[test] = labels[train][np.argmin(cdist(b, a, "cityblock"), axis=1)]
    return mean_rate(labels.tolist(), predicted.tolist())


def centre_rate(centres: np.ndarray, labels: np.ndarray, splits, warp: int) -> float:
    """Held-out rate of 1-NN between centre matrices (R, 5, c, k) read as sequences of c
    vectors (5 k each, standardised over the training set): summed Euclidean costs of
    cluster i against cluster i (``warp`` 0) or along the best DTW path (1)."""
    seq = centres.transpose(0, 2, 1, 3).reshape(len(centres), centres.shape[2], -1)
    predicted = np.empty(len(labels), dtype=object)
    for train, test in splits:
        std = seq[train].std(axis=0)
        std = np.where(std > 1e-12, std, np.inf)
        a, b = seq[train] / std, seq[test] / std
        if warp:
            cost = dtw_distances(list(b), list(a))
        else:
            cost = np.linalg.norm(b[:, None] - a[None], axis=-1).sum(axis=-1)
        predicted[test] = labels[train][np.argmin(cost, axis=1)]
    return mean_rate(labels.tolist(), predicted.tolist())


def progress_resampled(t: np.ndarray, q: np.ndarray, n_steps: int = 33) -> np.ndarray:
    """Joint angles (n, 20) resampled at equal steps of movement progress (path length in
    joint space, L1 [rad]) instead of clock time, (n_steps, 20)."""
    path = np.concatenate([[0.0], np.cumsum(np.abs(np.diff(q, axis=0)).sum(axis=1))])
    return resample(path + 1e-9 * np.arange(len(path)), q, n_steps)


def main() -> None:
    from tune_defaults import import_real  # the real datasets, imported as it does

    tmp = Path(tempfile.mkdtemp(prefix="studio-ablations-"))
    sets = {"demo": (REPO / "sessions" / "demo", "loo"), **import_real(tmp)}
    kin = KinematicsCache()
    variants = (
        "as they are",
        "minus the starting posture",
        "minus the recording's mean",
        "z-scored per recording",
        "with velocities",
        "time by movement progress",
    )
    warped: list[str] = []
    table = {v: [] for v in variants}
    for name, (folder, scheme) in sets.items():
        recs = list(Workspace.open(folder).recordings.values())
        labels = np.array([r.label for r in recs], dtype=object)
        splits = make_splits(labels.tolist(), [r.subject for r in recs], scheme, 5, 0)
        q = np.stack([normalised_demo(r, kin, 33)[1] for r in recs])  # (R, 33, 20)
        spread = q.std(axis=1, keepdims=True)
        data = {
            "as they are": q,
            "minus the starting posture": q - q[:, :START].mean(axis=1, keepdims=True),
            "minus the recording's mean": q - q.mean(axis=1, keepdims=True),
            "z-scored per recording": (q - q.mean(axis=1, keepdims=True))
            / np.where(spread > 1e-6, spread, 1.0),
            "with velocities": np.concatenate([q[:, 1:], np.diff(q, axis=1)], axis=-1),
            "time by movement progress": np.stack(
                [progress_resampled(r.t, r.joint_angles()) for r in recs]
            ),
        }
        for v in variants:
            table[v].append(100 * nearest_rate(data[v], labels, splits))
        tips = np.stack([normalised_demo(r, kin, 33)[0] for r in recs])
        ((joints, _),) = feature_blocks(tips, q, "joints")
        centres = centre_matrices(joints, ModelSpec().model_params())  # (R, 5, c, 4)
        warped.append(
            " / ".join(f"{100 * centre_rate(centres, labels, splits, w):.1f}" for w in (0, 1))
        )
        if scheme == "loso":
            v = centres.reshape(len(recs), -1)
            subjects = np.array([r.subject for r in recs])
            predicted = np.empty(len(recs), dtype=object)
            for i in range(len(recs)):
                same = np.flatnonzero((subjects == subjects[i]) & (np.arange(len(recs)) != i))
                predicted[i] = labels[same][np.argmin(np.abs(v[same] - v[i]).sum(axis=1))]
            within = 100 * mean_rate(labels.tolist(), predicted.tolist())
            print(f"{name}: 1-NN within each wearer's own trials {within:.1f} %")
    print("1-NN on 33-step joint angles, held out [%]: " + " / ".join(sets))
    for v in variants:
        print(f"  {v:28s} " + " / ".join(f"{x:.1f}" for x in table[v]))
    print("1-NN on the joint-angle centres (c = 10) as sequences of c vectors, Euclidean local")
    print("cost, without warping / with DTW, held out [%]:")
    for name, text in zip(sets, warped, strict=True):
        print(f"  {name:28s} {text}")


if __name__ == "__main__":
    main()
