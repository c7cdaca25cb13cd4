"""JSON serialisation of :class:`~studio.fuzzy.TimeClusterModel`.

Layout (version 1)::

    {"type": "TimeClusterModel", "version": 1,
     "params": {...constructor arguments...},
     "state": null | {"batched": bool, "time_range": [t_min, t_max], "m_proj": float,
                      "clamp": bool, "time_centers": [[...]], "output_centers": [[[...]]],
                      "A": ..., "d": ..., "proj_widths": ..., "proj_norms": ...,
                      "n_iter": [...], "converged": [...], "modelling_error": [...]}}

Floats are written with Python's shortest round-trip repr, so a model read back predicts
bit for bit what the original predicted. The training memberships and the clustering
result are not stored.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from studio.errors import FormatError

from ._hyperparameters import PARAM_NAMES, json_params

if TYPE_CHECKING:
    from .ts_model import TimeClusterModel

FORMAT_TYPE = "TimeClusterModel"
FORMAT_VERSION = 1

_FLOAT_STATE = (
    ("time_centers", "time_centers_", 2),
    ("output_centers", "output_centers_", 3),
    ("A", "A_", 3),
    ("d", "d_", 3),
    ("proj_widths", "proj_widths_", 2),
    ("proj_norms", "proj_norms_", 2),
    ("modelling_error", "modelling_error_", 1),
)


def model_to_dict(model: TimeClusterModel) -> dict[str, Any]:
    """Describe a (fitted or unfitted) model with plain JSON types."""
    state = None
    if hasattr(model, "A_"):
        state = {key: getattr(model, attr).tolist() for key, attr, _ in _FLOAT_STATE}
        state.update(
            batched=bool(model.batched_),
            time_range=list(model.time_range_),
            m_proj=float(model.m_proj_),
            clamp=bool(model.clamp_),
            n_iter=[int(i) for i in model.n_iter_],
            converged=[bool(c) for c in model.converged_],
        )
    return {
        "type": FORMAT_TYPE,
        "version": FORMAT_VERSION,
        "params": json_params(model.get_params()),
        "state": state,
    }


def model_from_dict(cls: type[TimeClusterModel], data: dict[str, Any]) -> TimeClusterModel:
    """Rebuild a model from :func:`model_to_dict` output.

    Raises:
        FormatError: not a TimeClusterModel description, an unknown version, or missing /
            malformed fields.
    """
    if not isinstance(data, dict) or data.get("type") != FORMAT_TYPE:
        raise FormatError(f"not a {FORMAT_TYPE} description (type={_get(data, 'type')!r})")
    if data.get("version") != FORMAT_VERSION:
        raise FormatError(
            f"{FORMAT_TYPE} version {data.get('version')!r} is not supported; "
            f"this code reads version {FORMAT_VERSION}"
        )
    params = data.get("params")
    if not isinstance(params, dict) or set(params) != set(PARAM_NAMES):
        raise FormatError(f"{FORMAT_TYPE}: params must name exactly {', '.join(PARAM_NAMES)}")
    params = dict(params)
    if params["beta"] == "inf":
        params["beta"] = float("inf")
    model = cls(**params)
    state = data.get("state")
    if state is None:
        return model
    try:
        for key, attr, ndim in _FLOAT_STATE:
            value = np.array(state[key], dtype=np.float64)
            if value.ndim != ndim:
                raise FormatError(f"{FORMAT_TYPE}: state {key!r} must be {ndim}-D")
            setattr(model, attr, value)
        model.batched_ = bool(state["batched"])
        model.time_range_ = (float(state["time_range"][0]), float(state["time_range"][1]))
        model.m_proj_ = float(state["m_proj"])
        model.clamp_ = bool(state["clamp"])
        model.n_iter_ = np.array(state["n_iter"], dtype=np.int64)
        model.converged_ = np.array(state["converged"], dtype=bool)
    except (KeyError, IndexError, TypeError, ValueError) as exc:
        raise FormatError(f"{FORMAT_TYPE}: malformed state ({exc!r})") from None
    n_problems, n_clusters, n_outputs = model.A_.shape
    shapes_agree = (
        model.d_.shape == model.output_centers_.shape == model.A_.shape
        and model.time_centers_.shape
        == model.proj_widths_.shape
        == model.proj_norms_.shape
        == (n_problems, n_clusters)
    )
    if not shapes_agree:
        raise FormatError(f"{FORMAT_TYPE}: state arrays disagree in shape")
    return model


def _get(data: Any, key: str) -> Any:
    return data.get(key) if isinstance(data, dict) else type(data).__name__
