"""Raw glove samples -> Recording: the one path the importers and the demo generator share.

Lives with the recordings (not with the sensor maps in :mod:`studio.gloves`) so that the
data layer points one way: recordings use gloves, gloves never import recordings.
"""

from __future__ import annotations

from typing import Any

from studio.gloves.sensor_map import SensorMap
from studio.recordings.recording import Recording


def recording_from_raw(t, raw, sensor_map: SensorMap, **metadata: Any) -> Recording:
    """The one path from raw glove samples to a Recording (importers and demo generator).

    Args:
        t: sample times [s], shape (n,).
        raw: raw glove samples, shape (n, n_channels), columns in ``sensor_map`` order.
        sensor_map: the map that calibrates them.
        **metadata: Recording fields (label, subject, demo_index, glove, source, ...).

    Returns:
        A Recording whose ``q`` is ``sensor_map.apply(raw)``, with the raw channels kept,
        the map stored in ``calibration`` and ``measured_joints`` the joints the glove gave
        (``SensorMap.recorded_joints``: fed by a channel or coupled to a fed one).
    """
    q = sensor_map.apply(raw)
    calibration = dict(metadata.pop("calibration", {}) or {})
    calibration.setdefault("sensor_map", sensor_map.to_dict())
    calibration.setdefault("unmeasured", list(sensor_map.unmeasured_joints()))
    metadata.setdefault("glove", sensor_map.name)
    metadata.setdefault("measured_joints", sensor_map.recorded_joints())
    return Recording(
        t=t, q=q, raw=raw, sensor_names=sensor_map.sensor_names, calibration=calibration, **metadata
    )
