"""Time clustering and Takagi-Sugeno models of trajectories (pure numpy).

Product-space clustering (fuzzy c-means, Gustafson-Kessel, fuzzy c-elliptotypes), batched
over independent problems; projection of the clusters onto the time axis (eq. 5); and the
:class:`TimeClusterModel` estimator x(t) = sum_i w_i(t) (A_i t + d_i) (eq. 3-4).

Modules, in the order of the method: ``_validation`` (argument checks), ``_scaling``
(column scaling, the prepared problem), ``_partition`` (membership update, initial
partition), ``clustering`` (fcm, fce, gk) with their steps ``_fce`` and ``_gk``,
``_acceleration`` (the one iteration driver) with ``_extrapolation`` (SQUAREM, Anderson),
``_result`` (the clustering result), ``projection`` (eq. 5), ``local_models`` (eq. 3-4),
``_hyperparameters``, ``_ts_fit`` (the fitting steps, fit_jointly), ``ts_model``
(TimeClusterModel), ``serialisation`` (to_dict / from_dict); ``_workspace`` holds the work
arrays the steps reuse.
"""

from __future__ import annotations

from ._hyperparameters import EXTRAPOLATIONS as EXTRAPOLATIONS
from ._hyperparameters import METHODS as METHODS
from ._partition import memberships_from_sq_distances as memberships_from_sq_distances
from ._result import ClusteringResult as ClusteringResult
from ._scaling import SCALINGS as SCALINGS
from ._ts_fit import fit_jointly as fit_jointly
from .clustering import fce as fce
from .clustering import fcm as fcm
from .clustering import gk as gk
from .local_models import ESTIMATORS as ESTIMATORS
from .projection import PROJECTIONS as PROJECTIONS
from .projection import time_memberships as time_memberships
from .ts_model import TimeClusterModel as TimeClusterModel
