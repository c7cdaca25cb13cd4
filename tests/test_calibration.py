"""Glove library, DIP coupling and two-point flat/fist calibration."""

from __future__ import annotations

import json
from dataclasses import replace
from importlib import resources

import numpy as np
import pytest

from studio.errors import SensorMapError
from studio.gloves import (
    DEFAULT_DIP_COUPLING,
    FIST_POSE,
    FLAT_POSE,
    SensorMap,
    apply_dip_coupling,
    calibrate_from_poses,
    load_glove_map,
    shipped_glove_maps,
)
from studio.gloves.calibration import is_abduction
from studio.hand.joints import JOINT_INDEX, JOINT_NAMES, N_JOINTS
from studio.recordings.from_glove import recording_from_raw


# ----------------------------------------------------------------------------- library
def test_shipped_maps_load_through_importlib_resources(tmp_path):
    names = shipped_glove_maps()
    assert {"cyberglove18", "cyberglove22", "ninapro_cyberglove2", "west_hogan_r2g"} <= set(names)
    folder = resources.files("studio.gloves").joinpath("maps")
    for name in names:
        assert folder.joinpath(f"{name}.json").is_file()
        sm = load_glove_map(name)
        assert sm.name == name and sm.description
    assert len(load_glove_map("cyberglove18").channels) == 18
    assert len(load_glove_map("cyberglove22").channels) == 22
    path = tmp_path / "mine.json"
    path.write_text(json.dumps(load_glove_map("cyberglove18").to_dict()))
    assert load_glove_map(path).to_dict() == load_glove_map("cyberglove18").to_dict()
    sm = load_glove_map("cyberglove22")
    assert load_glove_map(sm) is sm


def test_unknown_map_lists_the_shipped_names(tmp_path):
    with pytest.raises(
        SensorMapError,
        match=r"unknown glove map 'cyberglove99'.*shipped maps: "
        r"'cyberglove18', 'cyberglove22'",
    ):
        load_glove_map("cyberglove99")
    with pytest.raises(SensorMapError, match=r"missing\.json does not exist"):
        load_glove_map(tmp_path / "missing.json")


def test_ninapro_map_says_its_order_is_unsettled():
    sm = load_glove_map("ninapro_cyberglove2")
    assert [c.column for c in sm.channels] == list(range(22))
    assert sm.sample_rate == 100.0 and "UNSETTLED" in sm.description


# ----------------------------------------------------------------------------- coupling
def test_dip_follows_pip_where_the_glove_has_no_dip_sensor():
    rng = np.random.default_rng(3)
    cg18, cg22 = load_glove_map("cyberglove18"), load_glove_map("cyberglove22")
    raw = rng.uniform(0, 255, (40, 18))
    q = cg18.apply(raw)
    for f in ("index", "middle", "ring", "pinkie"):
        np.testing.assert_allclose(
            q[:, JOINT_INDEX[f"{f}_dip"]], q[:, JOINT_INDEX[f"{f}_pip"]] * 2.0 / 3.0
        )
    half = replace(cg18, dip_coupling=0.5).apply(raw)
    np.testing.assert_allclose(
        half[:, JOINT_INDEX["ring_dip"]], 0.5 * half[:, JOINT_INDEX["ring_pip"]]
    )
    raw22 = rng.uniform(0, 255, (40, 22))
    q22 = cg22.apply(raw22)  # own DIP sensors: no coupling
    k = cg22.sensor_names.index("index_dip")
    expected = np.radians(0.45 * raw22[:, k] - 27)
    np.testing.assert_allclose(q22[:, JOINT_INDEX["index_dip"]], expected)
    assert DEFAULT_DIP_COUPLING == pytest.approx(2 / 3)


def test_apply_dip_coupling_needs_a_measured_pip():
    q = np.ones((3, N_JOINTS))
    q[:, JOINT_INDEX["index_dip"]] = 0.0
    apply_dip_coupling(q, ["index_pip"], ratio=0.6)
    assert np.allclose(q[:, JOINT_INDEX["index_dip"]], 0.6)
    before = q.copy()
    apply_dip_coupling(q, [], ratio=0.6)  # nothing measured: nothing filled
    assert np.array_equal(q, before)


# -------------------------------------------------------------------------- calibration
def true_glove(nominal: SensorMap, seed: int) -> SensorMap:
    """The nominal map with every gain and offset perturbed: the subject's real glove."""
    rng = np.random.default_rng(seed)
    chans = tuple(
        replace(c, gain=c.gain * rng.uniform(0.7, 1.3), offset=c.offset + rng.uniform(-8, 8))
        if c.joint
        else c
        for c in nominal.channels
    )
    return replace(nominal, channels=chans)


def pose_samples(glove: SensorMap, pose: dict, n: int, seed: int) -> np.ndarray:
    """(n, n_channels) raw samples of a held pose, with zero-mean noise."""
    q = np.tile([pose[j] for j in JOINT_NAMES], (n, 1))
    raw = glove.invert(q)
    noise = np.random.default_rng(seed).normal(0, 1.5, raw.shape)
    return raw + noise - noise.mean(axis=0)


TILTED_FLAT = {"index_mcp": 0.1, "thumb_rot": 0.2, "ring_abd": -0.05, "thumb_abd": 0.15}


@pytest.mark.parametrize("name", ["cyberglove18", "cyberglove22"])
@pytest.mark.parametrize("flat_pose", [None, TILTED_FLAT])
def test_two_point_calibration_recovers_gains_and_offsets(name, flat_pose):
    nominal = load_glove_map(name)
    truth = true_glove(nominal, seed=5)
    flat_angles = {**FLAT_POSE, **(flat_pose or {})}
    flat = pose_samples(truth, flat_angles, 60, seed=6)
    fist = pose_samples(truth, FIST_POSE, 60, seed=7)
    cal = calibrate_from_poses(nominal, flat, fist, flat_pose=flat_pose)
    for c_nom, c_true, c_cal in zip(nominal.channels, truth.channels, cal.channels, strict=True):
        if c_nom.joint is None:
            assert c_cal == c_nom
        elif is_abduction(c_nom.joint):
            assert c_cal.gain == c_nom.gain  # nominal gain, re-zeroed offset
        else:
            assert c_cal.gain == pytest.approx(c_true.gain, rel=1e-9)
            assert c_cal.offset == pytest.approx(c_true.offset, rel=1e-9, abs=1e-9)
    q_flat = cal.apply(flat.mean(axis=0, keepdims=True))[0]
    q_fist = cal.apply(fist.mean(axis=0, keepdims=True))[0]
    measured = [JOINT_INDEX[j] for j in cal.measured_joints()]
    expected_flat = [flat_angles[JOINT_NAMES[k]] for k in measured]
    np.testing.assert_allclose(q_flat[measured], expected_flat, atol=1e-9)
    fist_flex = [JOINT_INDEX[j] for j in cal.measured_joints() if not is_abduction(j)]
    np.testing.assert_allclose(q_fist[fist_flex], [FIST_POSE[JOINT_NAMES[k]] for k in fist_flex])
    assert not np.allclose(
        nominal.apply(fist.mean(0, keepdims=True))[0][fist_flex], q_fist[fist_flex], atol=1e-3
    )  # the nominal map was off


def test_calibration_is_stored_and_reaches_the_recording():
    nominal = load_glove_map("cyberglove18")
    truth = true_glove(nominal, seed=8)
    flat, fist = pose_samples(truth, FLAT_POSE, 10, 1), pose_samples(truth, FIST_POSE, 12, 2)
    cal = calibrate_from_poses(nominal, flat, fist, fist_pose={"index_mcp": 1.2})
    info = cal.extra["calibration"]
    assert info["method"] == "two-point flat hand / fist" and info["nominal_map"] == "cyberglove18"
    assert info["fist_pose_rad"]["index_mcp"] == 1.2 and info["n_fist_samples"] == 12
    assert "middle_index_abduction" in info["offset_rezeroed"]
    assert SensorMap.from_dict(cal.to_dict()).to_dict() == cal.to_dict()
    rec = recording_from_raw(np.arange(12) * 0.01, fist, cal)
    assert rec.calibration["sensor_map"]["extra"]["calibration"]["n_flat_samples"] == 10
    assert rec.q[:, JOINT_INDEX["index_mcp"]].mean() == pytest.approx(1.2)


def test_bad_calibration_input_names_the_channel():
    nominal = load_glove_map("cyberglove18")
    truth = true_glove(nominal, seed=9)
    flat, fist = pose_samples(truth, FLAT_POSE, 5, 1), pose_samples(truth, FIST_POSE, 5, 2)
    stuck = fist.copy()
    k = nominal.sensor_names.index("ring_pip")
    stuck[:, k] = flat[:, k].mean()
    with pytest.raises(SensorMapError, match=r"channel 'ring_pip' \(ring_pip\) does not change"):
        calibrate_from_poses(nominal, flat, stuck)
    with pytest.raises(SensorMapError, match=r"fist samples must have shape \(n, 18\).*\(5, 17\)"):
        calibrate_from_poses(nominal, flat, fist[:, :17])
    nan = flat.copy()
    nan[2, nominal.sensor_names.index("thumb_ip")] = np.nan
    with pytest.raises(SensorMapError, match=r"NaN or inf in channel\(s\) \['thumb_ip'\]"):
        calibrate_from_poses(nominal, nan, fist)
    with pytest.raises(SensorMapError, match=r"fist pose names unknown joint 'index_tip'"):
        calibrate_from_poses(nominal, flat, fist, fist_pose={"index_tip": 1.0})
    with pytest.raises(SensorMapError, match=r"channel 'thumb_rotation': solved gain .* opposite"):
        calibrate_from_poses(nominal, fist, flat)  # poses swapped
    swapped = calibrate_from_poses(nominal, fist, flat, allow_sign_flip=True)
    assert swapped.channels[0].gain < 0
    with pytest.raises(SensorMapError, match=r"same angle"):
        calibrate_from_poses(nominal, flat, fist, fist_pose={"index_pip": 0.0})
