"""Baum-Welch and scoring of diagonal-covariance Gaussian HMMs, vectorised over models
and sequences.

The same estimates as hmmlearn's ``GaussianHMM(covariance_type="diag",
implementation="log")`` fitted one iteration at a time by
:func:`~studio.recognition.baselines.baum_welch.baum_welch` (same E-step in log space,
same M-step with hmmlearn's default priors ``covars_prior = 1e-2``, ``transmat_prior = 1``,
``means_weight = 0``; zero transitions stay zero; ``startprob`` kept; an unusable
re-estimate is discarded), but for the L models of a classifier and their sequences of
one length T at once: only the loop over the T time steps stays in Python. hmmlearn's
per-call overhead made the HMM baseline the slowest part of an evaluation (a
leave-one-out fold of the demo fitted its 15 models in 2.5 s).

Shapes: L models, S states, k features, D sequences (per model, padded with weight 0),
T steps.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from studio.recognition.baselines.baum_welch import EM_TOL

COVARS_PRIOR = 1e-2
"""hmmlearn's default ``covars_prior`` of GaussianHMM (added to each variance's numerator)."""


@dataclass
class DiagParams:
    """L left-to-right diagonal HMMs: start (L, S), transitions (L, S, S), means (L, S, k)
    and variances (L, S, k) [squared feature units]."""

    startprob: np.ndarray
    transmat: np.ndarray
    means: np.ndarray
    covars: np.ndarray

    def take(self, mask: np.ndarray, other: DiagParams) -> DiagParams:
        """These parameters where ``mask`` (L,) is True, ``other``'s elsewhere."""
        pick = [
            np.where(mask.reshape(-1, *([1] * (a.ndim - 1))), a, b)
            for a, b in zip(self.arrays(), other.arrays(), strict=True)
        ]
        return DiagParams(*pick)

    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        return self.startprob, self.transmat, self.means, self.covars


def _logsumexp(a: np.ndarray, axis: int) -> np.ndarray:
    """log sum exp along ``axis`` (an all -inf slice gives -inf)."""
    top = np.max(a, axis=axis, keepdims=True)
    top = np.where(np.isfinite(top), top, 0.0)
    with np.errstate(divide="ignore"):
        out = np.log(np.sum(np.exp(a - top), axis=axis, keepdims=True)) + top
    return np.squeeze(out, axis=axis)


def _log(a: np.ndarray) -> np.ndarray:
    with np.errstate(divide="ignore"):
        return np.log(a)


def log_emissions(x: np.ndarray, p: DiagParams) -> np.ndarray:
    """log N(x_t; mu_s, diag cov_s) [nats] for x (L or 1, D, T, k): shape (L, D, T, S).

    hmmlearn's expanded formula, so that the values agree with its ``score``."""
    means, covars = p.means, p.covars
    k = x.shape[-1]
    const = k * np.log(2 * np.pi) + np.log(covars).sum(-1) + (means**2 / covars).sum(-1)
    n_x, n_d, n_t, _ = x.shape
    flat = x.reshape(n_x, n_d * n_t, k)
    cross = flat @ np.swapaxes(means / covars, -1, -2)  # (L, D T, S)
    square = (flat**2) @ np.swapaxes(1.0 / covars, -1, -2)
    out = -0.5 * (const[:, None, :] - 2 * cross + square)
    return out.reshape(len(out), n_d, n_t, -1)


def _forward(log_b: np.ndarray, p: DiagParams) -> np.ndarray:
    """log alpha, shape (L, D, T, S), from log emissions (L, D, T, S)."""
    log_a = _log(p.transmat)[:, None]  # (L, 1, S, S)
    alpha = np.empty_like(log_b)
    alpha[:, :, 0] = _log(p.startprob)[:, None] + log_b[:, :, 0]
    for t in range(1, log_b.shape[2]):
        alpha[:, :, t] = _logsumexp(alpha[:, :, t - 1, :, None] + log_a, axis=-2) + log_b[:, :, t]
    return alpha


def _backward(log_b: np.ndarray, p: DiagParams) -> np.ndarray:
    """log beta, shape (L, D, T, S)."""
    log_a = _log(p.transmat)[:, None]
    beta = np.empty_like(log_b)
    beta[:, :, -1] = 0.0
    for t in range(log_b.shape[2] - 2, -1, -1):
        nxt = (log_b[:, :, t + 1] + beta[:, :, t + 1])[:, :, None, :]
        beta[:, :, t] = _logsumexp(log_a + nxt, axis=-1)
    return beta


def log_likelihoods(p: DiagParams, x: np.ndarray) -> np.ndarray:
    """Log-likelihood [nats] of each sequence x (Q, T, k) under each model: (Q, L)."""
    alpha = _forward(log_emissions(x[None], p), p)
    return _logsumexp(alpha[:, :, -1], axis=-1).T


def _posteriors_log(log_b: np.ndarray, p: DiagParams) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """State posteriors gamma (L, D, T, S), transition posteriors xi (L, D, T-1, S, S) and
    log-likelihoods (L, D), in log space (as hmmlearn's ``implementation="log"``)."""
    alpha, beta = _forward(log_b, p), _backward(log_b, p)
    ll = _logsumexp(alpha[:, :, -1], axis=-1)
    log_gamma = alpha + beta
    gamma = np.exp(log_gamma - _logsumexp(log_gamma, axis=-1)[..., None])
    log_xi = (
        alpha[:, :, :-1, :, None]
        + _log(p.transmat)[:, None, None]
        + (log_b[:, :, 1:] + beta[:, :, 1:])[:, :, :, None, :]
        - ll[:, :, None, None, None]
    )
    return gamma, np.exp(log_xi), ll


def _posteriors_scaled(
    log_b: np.ndarray, p: DiagParams
) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """What :func:`_posteriors_log` gives, by the scaled recursion (Rabiner): matrix
    products instead of log-sum-exps, several times faster. None where a scale factor
    underflows (then the log-space recursion is needed)."""
    top = log_b.max(axis=-1)  # (L, D, T)
    b = np.exp(log_b - top[..., None])
    a = p.transmat[:, None]  # (L, 1, S, S)
    n_t = b.shape[2]
    alpha, beta = np.empty_like(b), np.empty_like(b)
    scale = np.empty(b.shape[:3])
    current = p.startprob[:, None] * b[:, :, 0]
    for t in range(n_t):
        if t:
            current = (current[:, :, None, :] @ a)[:, :, 0] * b[:, :, t]
        scale[:, :, t] = current.sum(axis=-1)
        if not (scale[:, :, t] > 0).all():
            return None
        current = current / scale[:, :, t, None]
        alpha[:, :, t] = current
    beta[:, :, -1] = 1.0
    for t in range(n_t - 2, -1, -1):
        nxt = (b[:, :, t + 1] * beta[:, :, t + 1])[..., None]
        beta[:, :, t] = (a @ nxt)[..., 0] / scale[:, :, t + 1, None]
    gamma = alpha * beta
    gamma /= gamma.sum(axis=-1, keepdims=True)
    xi = (
        alpha[:, :, :-1, :, None]
        * a[:, :, None]
        * (b[:, :, 1:] * beta[:, :, 1:] / scale[:, :, 1:, None])[:, :, :, None, :]
    )
    return gamma, xi, (np.log(scale) + top).sum(axis=-1)


def _em_step(p: DiagParams, x: np.ndarray, w: np.ndarray) -> tuple[DiagParams, np.ndarray]:
    """One Baum-Welch iteration of every model on its sequences x (L, D, T, k) weighted by
    w (L, D) (0: padding): the re-estimates and each model's log-likelihood [nats] of its
    sequences before the step, shape (L,)."""
    log_b = log_emissions(x, p)
    found = _posteriors_scaled(log_b, p)
    gamma, xi_all, ll = found if found is not None else _posteriors_log(log_b, p)
    gamma = gamma * w[:, :, None, None]
    xi = (xi_all.sum(axis=2) * w[:, :, None, None]).sum(axis=1)
    trans = np.where(p.transmat == 0, 0.0, np.maximum(xi, 0.0))
    row = trans.sum(axis=-1, keepdims=True)
    trans = trans / np.where(row == 0, 1.0, row)
    post = gamma.sum(axis=(1, 2))[..., None]  # (L, S, 1)
    n_l, n_d, n_t, k = x.shape
    flat_gamma = np.swapaxes(gamma.reshape(n_l, n_d * n_t, -1), 1, 2)  # (L, S, D T)
    flat_x = x.reshape(n_l, n_d * n_t, k)
    obs, obs2 = flat_gamma @ flat_x, flat_gamma @ flat_x**2  # (L, S, k)
    with np.errstate(invalid="ignore", divide="ignore"):
        means = obs / post
        c_n = obs2 - 2 * means * obs + means**2 * post
        covars = (COVARS_PRIOR + c_n) / np.maximum(post, 1e-5)
    return DiagParams(p.startprob, trans, means, covars), (ll * w).sum(axis=1)


def _usable(p: DiagParams) -> np.ndarray:
    """Per model (L,): finite parameters, stochastic transition rows, positive variances."""
    finite = np.ones(p.means.shape[0], dtype=bool)
    for a in (p.transmat, p.means, p.covars):
        finite &= np.isfinite(a).reshape(len(a), -1).all(axis=1)
    with np.errstate(invalid="ignore"):
        rows = np.isclose(p.transmat.sum(axis=-1), 1.0).all(axis=-1)
        positive = p.covars.reshape(len(p.covars), -1).min(axis=1) > 0.0
    return finite & rows & positive


def baum_welch_diag(
    p: DiagParams, x: np.ndarray, w: np.ndarray, n_iter: int
) -> tuple[DiagParams, np.ndarray]:
    """Re-estimate every model on its sequences x (L, D, T, k), weights w (L, D), as
    :func:`~studio.recognition.baselines.baum_welch.baum_welch` does with hmmlearn.

    Returns:
        The last valid iterates and the accepted iterations per model (L,). A model stops
        after ``n_iter`` iterations, at an unusable re-estimate (discarded), or once an
        iteration raised its log-likelihood by less than ``EM_TOL`` nats.
    """
    n_models = p.means.shape[0]
    active = np.ones(n_models, dtype=bool)
    accepted = np.zeros(n_models, dtype=int)
    previous = np.full(n_models, -np.inf)
    for _ in range(n_iter):
        new, before_step = _em_step(p, x, w)
        take = active & _usable(new)
        p = new.take(take, p)
        accepted += take
        active = take & (before_step - previous >= EM_TOL)
        previous = np.where(take, before_step, previous)
        if not active.any():
            break
    return p, accepted
