"""Hidden Markov model recogniser: one left-to-right Gaussian HMM per grasp label.

A grasp unfolds in order (reach, preshape, close), so each label's model is a
left-to-right chain: it starts in state 0 (``startprob_`` fixed to [1, 0, ...]) and moves
only to itself or the next state (the last state is absorbing). Baum-Welch never turns a
zero probability into a non-zero one, so re-estimating ``transmat_`` keeps this
structure; ``startprob_`` is not re-estimated at all (``params="tmc"``).

Initialisation (``init_params=""``, set by hand): every training sequence is cut into
``n_states`` equal time segments; state s starts with the mean and (co)variance of the
samples of segment s, and a self-transition probability that gives each state an expected
stay of length / n_states steps. ``min_covar`` floors every variance, so features that are
constant within a label (or a segment) never make a covariance singular, and
:func:`~studio.recognition.baselines.baum_welch.baum_welch` keeps the last valid iterate
should a re-estimate degenerate anyway.

A recording is assigned the label whose model gives it the highest log-likelihood.
"""

from __future__ import annotations

import numpy as np

from studio.errors import ParameterError, choices
from studio.recognition.baselines.base import SequenceClassifier
from studio.recognition.baselines.baum_welch import baum_welch
from studio.recognition.baselines.diag_hmm import DiagParams, baum_welch_diag
from studio.recognition.baselines.diag_hmm import log_likelihoods as diag_log_likelihoods
from studio.recognition.baselines.features import check_features, check_n_steps
from studio.recordings.recording import Recording

COVARIANCE_TYPES = ("diag", "full", "spherical", "tied")

DIAG_ATTRIBUTES = ("startprob_", "transmat_", "means_", "_covars_")
"""A diagonal GaussianHMM's parameters, in :class:`DiagParams` order (compact variances)."""


def left_to_right(n_states: int, mean_length: float) -> tuple[np.ndarray, np.ndarray]:
    """Start probabilities (S,) and transition matrix (S, S) of a left-to-right chain.

    The self-transition probability p gives an expected stay 1 / (1 - p) of
    mean_length / n_states steps (clipped to [0.5, 0.95]).
    """
    stay = float(np.clip(1.0 - n_states / max(mean_length, 1.0), 0.5, 0.95))
    transmat = np.diag(np.full(n_states, stay)) + np.diag(np.full(n_states - 1, 1.0 - stay), 1)
    transmat[-1, -1] = 1.0
    startprob = np.zeros(n_states)
    startprob[0] = 1.0
    return startprob, transmat


def _segment_samples(sequences: list[np.ndarray], n_states: int) -> list[np.ndarray]:
    """Samples of each of n_states equal time segments, pooled over the sequences."""
    pooled: list[list[np.ndarray]] = [[] for _ in range(n_states)]
    for seq in sequences:
        state = np.minimum((np.arange(len(seq)) * n_states) // len(seq), n_states - 1)
        for s in range(n_states):
            pooled[s].append(seq[state == s])
    return [np.concatenate(p, axis=0) for p in pooled]


def _initial_covars(segments, covariance_type: str, min_covar: float) -> np.ndarray:
    """Per-segment (co)variances in hmmlearn's layout for the covariance type."""
    k = segments[0].shape[1]
    var = np.array([seg.var(axis=0) if len(seg) else np.ones(k) for seg in segments]) + min_covar
    if covariance_type == "diag":
        return var
    if covariance_type == "spherical":
        return var.mean(axis=1)
    if covariance_type == "full":
        return np.array([np.diag(v) for v in var])
    return np.diag(np.concatenate(segments, axis=0).var(axis=0) + min_covar)  # tied


class HMMClassifier(SequenceClassifier):
    """One left-to-right Gaussian HMM (hmmlearn ``GaussianHMM``) per grasp label.

    Args:
        n_states: hidden states per model (>= 2).
        n_steps: resample every recording to this many equidistant steps first (the
            paper's N = 33), or None to keep the recorded samples (then the sample rate
            shapes the state durations).
        covariance_type: one of :data:`COVARIANCE_TYPES`. ``"full"`` over-fits the few
            samples per state badly (about 20 points of accuracy lost in measurements).
        n_iter: Baum-Welch iterations at most (>= 1); it stops earlier when the
            log-likelihood gains less than
            :data:`~studio.recognition.baselines.baum_welch.EM_TOL` per iteration.
        seed: ``random_state`` of the models (the initialisation itself is deterministic).
        features: one of :data:`~studio.recognition.baselines.features.FEATURE_SETS`. The
            default adds joint velocities, which helped the HMM on both measured sets
            (demo leave-one-operator-out 0.88 -> 0.98, reach-to-grasp 0.39 -> 0.53).
        standardise: scale each feature by its training standard deviation first.
        min_covar: floor added to every variance [squared feature units; with
            ``standardise``, a fraction of the training variance].

    Attributes (after ``fit``):
        classes_: sorted labels, shape (n_classes,).
        models_: dict label -> fitted ``hmmlearn.hmm.GaussianHMM``.
        em_iterations_: dict label -> Baum-Welch iterations kept (see
            :func:`~studio.recognition.baselines.baum_welch.baum_welch`).
    """

    _param_names = (
        "n_states",
        "n_steps",
        "covariance_type",
        "n_iter",
        "seed",
        "features",
        "standardise",
        "min_covar",
    )

    def __init__(
        self,
        n_states: int = 5,
        n_steps: int | None = 33,
        covariance_type: str = "diag",
        n_iter: int = 20,
        seed: int = 0,
        features: str = "joints+velocity",
        standardise: bool = True,
        min_covar: float = 1e-2,
    ):
        self.n_states = n_states
        self.n_steps = n_steps
        self.covariance_type = covariance_type
        self.n_iter = n_iter
        self.seed = seed
        self.features = features
        self.standardise = standardise
        self.min_covar = min_covar

    def _check_params(self) -> None:
        if (
            isinstance(self.n_states, bool)
            or not isinstance(self.n_states, (int, np.integer))
            or self.n_states < 2
        ):
            raise ParameterError(f"n_states must be an integer >= 2, got {self.n_states!r}")
        check_n_steps(self.n_steps, minimum=max(4, int(self.n_states)))
        if self.covariance_type not in COVARIANCE_TYPES:
            raise ParameterError(
                f"unknown covariance_type {self.covariance_type!r}; "
                f"valid types: {choices(COVARIANCE_TYPES)}"
            )
        if (
            isinstance(self.n_iter, bool)
            or not isinstance(self.n_iter, (int, np.integer))
            or self.n_iter < 1
        ):
            raise ParameterError(f"n_iter must be an integer >= 1, got {self.n_iter!r}")
        if (
            isinstance(self.min_covar, bool)
            or not isinstance(self.min_covar, (int, float))
            or not self.min_covar > 0
        ):
            raise ParameterError(f"min_covar must be a positive number, got {self.min_covar!r}")
        check_features(self.features)

    def fit(self, recordings) -> HMMClassifier:
        """Fit one HMM per label on the training recordings; returns self."""
        self._check_params()
        sequences, labels = self._fit_features(
            recordings, self.n_steps, self.features, bool(self.standardise)
        )
        label_array = np.array(labels, dtype=object)
        own = {
            str(c): [s for s, lab in zip(sequences, label_array, strict=True) if lab == c]
            for c in self.classes_
        }
        self.models_ = {label: self._initial_model(seqs) for label, seqs in own.items()}
        if self._fast(sequences):
            self.em_iterations_ = self._fit_diag(own)
            return self
        self.em_iterations_ = {
            label: baum_welch(self.models_[label], seqs, int(self.n_iter))
            for label, seqs in own.items()
        }
        return self

    _vectorised = True
    """Fit and score diagonal models with :mod:`~studio.recognition.baselines.diag_hmm`
    (the same estimates as hmmlearn's, all models at once); False: hmmlearn, model by model."""

    def _fast(self, sequences: list[np.ndarray]) -> bool:
        """Whether the vectorised diagonal path applies (diag, sequences of one length)."""
        return (
            self._vectorised
            and self.covariance_type == "diag"
            and len({len(s) for s in sequences}) == 1
        )

    def _diag_params(self) -> DiagParams:
        """The models' parameters stacked in ``classes_`` order (variances (L, S, k))."""
        models = [self.models_[str(c)] for c in self.classes_]
        return DiagParams(*(np.stack([getattr(m, a) for m in models]) for a in DIAG_ATTRIBUTES))

    def _fit_diag(self, own: dict[str, list[np.ndarray]]) -> dict[str, int]:
        """Baum-Welch of every label's model at once; returns the accepted iterations.

        Each label's sequences (D_l, T, k) are padded to the largest D with weight 0."""
        n_max = max(len(seqs) for seqs in own.values())
        x = np.stack([np.stack(seqs + seqs[:1] * (n_max - len(seqs))) for seqs in own.values()])
        w = np.array([[1.0] * len(seqs) + [0.0] * (n_max - len(seqs)) for seqs in own.values()])
        fitted, accepted = baum_welch_diag(self._diag_params(), x, w, int(self.n_iter))
        for j, label in enumerate(own):
            model = self.models_[label]
            model.transmat_, model.means_ = fitted.transmat[j], fitted.means[j]
            model.covars_ = fitted.covars[j]
        return {label: int(a) for label, a in zip(own, accepted, strict=True)}

    def _initial_model(self, own: list[np.ndarray]):
        """A left-to-right GaussianHMM initialised from equal time segments of ``own``."""
        from hmmlearn.hmm import GaussianHMM  # type: ignore[import-untyped]

        segments = _segment_samples(own, self.n_states)
        model = GaussianHMM(
            n_components=self.n_states,
            covariance_type=self.covariance_type,
            min_covar=self.min_covar,
            n_iter=1,
            tol=0.0,
            random_state=self.seed,
            params="tmc",
            init_params="",
            implementation="log",
        )
        model.n_features = self.n_features_
        model.startprob_, model.transmat_ = left_to_right(
            self.n_states, float(np.mean([len(s) for s in own]))
        )
        model.means_ = np.array(
            [seg.mean(axis=0) if len(seg) else np.zeros(self.n_features_) for seg in segments]
        )
        model.covars_ = _initial_covars(segments, self.covariance_type, self.min_covar)
        return model

    def log_likelihoods(self, recordings) -> np.ndarray:
        """Log-likelihood [nats] of each recording under each label's model.

        Returns:
            shape (Q, n_classes), columns in ``classes_`` order.
        """
        sequences = self._sequences(recordings)
        if self._fast(sequences):
            return diag_log_likelihoods(self._diag_params(), np.stack(sequences))
        return np.array(
            [[self.models_[str(c)].score(seq) for c in self.classes_] for seq in sequences]
        )

    def rank(self, recording: Recording) -> list[tuple[str, float]]:
        """Every label with its model's log-likelihood [nats], highest (best) first."""
        scores = self.log_likelihoods([recording])[0]
        order = np.argsort(-scores, kind="stable")
        return [(str(self.classes_[c]), float(scores[c])) for c in order]

    def predict(self, recordings) -> list[str]:
        """The label of the most likely model for each recording."""
        scores = self.log_likelihoods(recordings)
        return [str(self.classes_[c]) for c in np.argmax(scores, axis=1)]
