import numpy as np
import pytest

from studio.errors import RecordingError, StudioError
from studio.hand.joints import JOINT_NAMES
from studio.recordings.recording import Recording


def test_valid_recording_is_immutable_copy(make_recording):
    rec = make_recording()
    assert rec.q.shape == (40, len(JOINT_NAMES))
    assert rec.duration > 0 and rec.sample_rate > 0
    with pytest.raises(ValueError):
        rec.q[0, 0] = 1.0  # read-only
    q = np.zeros((3, 20))
    r = Recording(t=[0, 1, 2], q=q)
    q[0, 0] = 5.0
    assert r.q[0, 0] == 0.0  # the recording copied its input


@pytest.mark.parametrize(
    "change, match",
    [
        (dict(t=[0.0, 0.1, 0.1]), r"not strictly increasing at sample 2"),
        (dict(t=[0.0, 0.2, 0.1]), r"not strictly increasing at sample 2"),
        (dict(q=np.full((3, 20), np.nan)), r"NaN at row 0, column 0"),
        (dict(q=np.zeros((3, 19))), r"shape \(3, 19\), expected \(3, 20\)"),
        (dict(q=np.zeros(20)), r"expected 2-D"),
        (dict(t=[0.0]), r"at least 2 samples"),
        (dict(hand_scale=0.0), r"hand_scale"),
        (dict(joint_names=("bogus",) * 20), r"unknown joint name"),
        (dict(raw=np.zeros((3, 2)), sensor_names=("a",)), r"2 channels but 1 sensor names"),
        (dict(raw=np.zeros((2, 1)), sensor_names=("a",)), r"raw has 2 rows but there are 3"),
        (dict(extra={"x": object()}), r"JSON"),
    ],
)
def test_invalid_recordings_raise(change, match):
    fields = dict(t=[0.0, 0.1, 0.2], q=np.zeros((3, 20)))
    fields.update(change)
    with pytest.raises(RecordingError, match=match):
        Recording(**fields)


def test_inf_in_raw_names_row_and_column():
    raw = np.zeros((3, 2))
    raw[2, 1] = np.inf
    with pytest.raises(
        StudioError, match=r"raw: 1 non-finite value\(s\); first is inf at row 2, column 1"
    ):
        Recording(t=[0, 1, 2], q=np.zeros((3, 20)), raw=raw, sensor_names=("a", "b"))


def test_joint_angles_reorders(make_recording):
    rec = make_recording()
    sub = rec.joint_angles(["thumb_ip", "index_abd"])
    assert np.array_equal(sub, rec.q[:, [19, 0]])
    with pytest.raises(RecordingError):
        Recording(t=[0, 1], q=np.zeros((2, 1)), joint_names=("index_mcp",)).joint_angles(
            ["index_pip"]
        )
