"""Glove sensor maps and calibration."""

from studio.gloves.calibration import FIST_POSE as FIST_POSE
from studio.gloves.calibration import FLAT_POSE as FLAT_POSE
from studio.gloves.calibration import calibrate_from_poses as calibrate_from_poses
from studio.gloves.coupling import DEFAULT_DIP_COUPLING as DEFAULT_DIP_COUPLING
from studio.gloves.coupling import apply_dip_coupling as apply_dip_coupling
from studio.gloves.library import load_glove_map as load_glove_map
from studio.gloves.library import shipped_glove_maps as shipped_glove_maps
from studio.gloves.sensor_map import Channel as Channel
from studio.gloves.sensor_map import SensorMap as SensorMap
