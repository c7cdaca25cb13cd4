import json

import numpy as np
import pytest
from mcap.reader import make_reader

from studio.errors import FormatError
from studio.recordings.mcap_io import read_recording, write_recording


def test_round_trip_identical(tmp_path, make_recording):
    rec = make_recording(
        calibration={"sensor_map": {"name": "x"}}, extra={"note": "ü"}, hand_scale=1.07
    )
    path = write_recording(tmp_path / "r.mcap", rec)
    back = read_recording(path)
    assert back.same_as(rec)
    assert np.array_equal(back.t, rec.t) and np.array_equal(back.q, rec.q)
    assert back.hand_scale == 1.07 and back.extra == {"note": "ü"}
    assert [p.name for p in tmp_path.iterdir()] == ["r.mcap"]  # no temporary file left


def test_round_trip_without_raw(tmp_path, make_recording):
    rec = make_recording(raw=False)
    back = read_recording(write_recording(tmp_path / "r.mcap", rec))
    assert back.raw is None and back.sensor_names is None and back.same_as(rec)


def test_foxglove_schemas_and_channels(tmp_path, make_recording):
    rec = make_recording(n=12)
    path = write_recording(tmp_path / "r.mcap", rec, frames_rate_hz=1e6)
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        schemas = {s.name: s.encoding for s in summary.schemas.values()}
        assert schemas == {
            "foxglove.JointStates": "jsonschema",
            "foxglove.FrameTransforms": "jsonschema",
            "studio.GloveSamples": "jsonschema",
        }
        counts = {
            summary.channels[c].topic: n
            for c, n in summary.statistics.channel_message_counts.items()
        }
        assert counts == {"/hand/joint_states": 12, "/tf": 12, "/glove/raw": 12}
        frames = [json.loads(m.data) for _, _, m in reader.iter_messages(topics=["/tf"])]
    tf = frames[0]["transforms"]
    assert [t["child_frame_id"] for t in tf] == [
        "index_tip",
        "middle_tip",
        "ring_tip",
        "pinkie_tip",
        "thumb_tip",
    ]
    quat = np.array([[t["rotation"][k] for k in "xyzw"] for t in tf])
    np.testing.assert_allclose(np.linalg.norm(quat, axis=1), 1.0, atol=1e-5)


def test_frames_are_thinned_to_the_display_rate(tmp_path):
    from studio.recordings.recording import Recording

    rec = Recording(t=np.arange(100) / 90.0, q=np.zeros((100, 20)))  # 90 Hz
    path = write_recording(tmp_path / "r.mcap", rec, frames_rate_hz=30.0)
    with open(path, "rb") as f:
        stamps = [m.log_time for _, _, m in make_reader(f).iter_messages(topics=["/tf"])]
    assert len(stamps) == 34  # every 3rd of 100 samples
    assert np.allclose(np.diff(stamps), 3 / 90.0 * 1e9, atol=1)


def test_log_times_increase_from_zero(tmp_path, make_recording):
    rec = make_recording(n=5)
    path = write_recording(tmp_path / "r.mcap", rec)
    with open(path, "rb") as f:
        times = [
            m.log_time for _, _, m in make_reader(f).iter_messages(topics=["/hand/joint_states"])
        ]
    assert times[0] == 0 and all(b > a for a, b in zip(times, times[1:], strict=False))


@pytest.mark.parametrize(
    "content, match",
    [(b"", "empty file"), (b"not an mcap file at all", "not an MCAP file")],
)
def test_bad_files(tmp_path, content, match):
    p = tmp_path / "bad.mcap"
    p.write_bytes(content)
    with pytest.raises(FormatError, match=match):
        read_recording(p)


def test_truncated_file(tmp_path, make_recording):
    path = write_recording(tmp_path / "r.mcap", make_recording())
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    with pytest.raises(FormatError, match=r"r\.mcap: unreadable or truncated"):
        read_recording(path)


def test_missing_file(tmp_path):
    with pytest.raises(FormatError, match="no such file"):
        read_recording(tmp_path / "nope.mcap")


def test_failed_write_leaves_old_file(tmp_path, make_recording):
    path = write_recording(tmp_path / "r.mcap", make_recording(seed=1))
    before = path.read_bytes()

    def boom(rec):
        raise RuntimeError("disk full")

    with pytest.raises(RuntimeError):
        write_recording(path, make_recording(seed=2), frames_fn=boom)
    assert path.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["r.mcap"]
