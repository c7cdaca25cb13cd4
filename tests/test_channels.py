"""Features that do not hide the data: measured joints recorded by the import, dead sensors
found, and recognition on the measured, live joints only (studio.recordings.channels)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from studio.cli.main import main
from studio.demo.dataset import generate_demo
from studio.hand.joints import JOINT_NAMES
from studio.recognition.evaluate import evaluate_recordings
from studio.recognition.ts_evaluation import ts_held_out_distances
from studio.recordings.channels import (
    DEAD_RANGE_RAD,
    joint_channels,
    masked_joint_angles,
    recognition_view,
)
from studio.recordings.csv_import import import_csv
from studio.recordings.dataset import load_dataset
from studio.recordings.mcap_io import _recording, read_recording, write_recording
from studio.recordings.recording import Recording
from studio.spec import ModelSpec
from studio.workspace import Workspace

GRASPS = ("cylinder", "hammer", "big_ball", "precision_cube")
UNMAPPED = "thumb_ip"  # no column feeds it: filled with 0 rad, unmeasured
NOT_IN_DEMO = "middle_abd"  # the demo glove does not measure it either (0 rad): not mapped
COUPLED = "index_dip"  # no column, but coupled to the measured index_pip: measured
DEAD_JOINT = "ring_abd"  # fed by a sensor that never moves


@pytest.fixture(scope="module")
def demo_recordings() -> list[Recording]:
    recs = generate_demo(seed=3, n_operators=2, demos_per_operator=2)
    chosen = [r for r in recs if r.label in GRASPS]
    assert len({r.label for r in chosen}) == len(GRASPS)
    return chosen


def _map(with_dead: bool) -> dict:
    skip = {UNMAPPED, NOT_IN_DEMO, COUPLED, DEAD_JOINT}
    channels = [
        {"column": j, "joint": j, "gain": 1.0, "offset": 0.0, "unit": "rad"}
        for j in JOINT_NAMES
        if j not in skip
    ]
    if with_dead:  # a stuck sensor: one raw count of 0.45 deg, flickering by less than one
        channels.append(
            {"column": "dead", "joint": DEAD_JOINT, "gain": 0.45, "offset": 10.0, "unit": "deg"}
        )
    return {"name": "test-glove", "time": {"column": "time", "unit": "s"}, "channels": channels}


def _write_csv_tree(root: Path, recs: list[Recording], with_dead: bool) -> Path:
    """One CSV per recording (label folders), the joint angles [rad] as columns; with
    ``with_dead`` a column 'dead' whose reading flickers by under one raw count."""
    rng = np.random.default_rng(7)
    for k, rec in enumerate(recs):
        folder = root / rec.label
        folder.mkdir(parents=True, exist_ok=True)
        header = ["time", *JOINT_NAMES]
        table = np.column_stack([rec.t, rec.q])
        if with_dead:  # 40 counts with +/- 0.4 counts of noise: 0.36 deg range at most
            header.append("dead")
            table = np.column_stack([table, 40.0 + rng.uniform(-0.4, 0.4, rec.n_samples)])
        lines = [",".join(header)] + [",".join(repr(float(v)) for v in row) for row in table]
        (folder / f"{rec.subject}_{k:03d}.csv").write_text("\n".join(lines) + "\n")
    return root


@pytest.fixture(scope="module")
def imported(tmp_path_factory, demo_recordings):
    """The same recordings imported through a sensor map without and with a dead sensor."""
    out = {}
    for with_dead in (False, True):
        root = tmp_path_factory.mktemp("dead" if with_dead else "clean")
        map_path = root / "glove.json"
        map_path.write_text(json.dumps(_map(with_dead)))
        errors: dict[str, str] = {}
        recs = import_csv(
            _write_csv_tree(root / "csv", demo_recordings, with_dead), map_path, errors=errors
        )
        assert not errors
        out[with_dead] = recs
    return out


def test_import_records_measured_coupled_and_unmeasured_joints(imported):
    rec = imported[True][0]
    assert UNMAPPED not in rec.measured
    assert COUPLED in rec.measured  # derived by the coupling from a measured PIP
    assert DEAD_JOINT in rec.measured  # a sensor feeds it (it is found dead over the set)
    assert np.all(rec.joint_angles([UNMAPPED]) == 0.0)
    clean = imported[False][0]
    assert DEAD_JOINT not in clean.measured and UNMAPPED not in clean.measured


def test_measured_joints_survive_mcap_and_old_files_load_as_all_measured(tmp_path, imported):
    rec = imported[True][0]
    back = read_recording(write_recording(tmp_path / "r.mcap", rec, frames_fn=None))
    assert back.measured == rec.measured and back.measured_joints is not None
    assert back.same_as(rec)
    # a file written before the field existed has no 'measured_joints' entry
    meta = {
        "studio.recording": {
            k: json.dumps(v)
            for k, v in {
                **rec.metadata(),
                "joint_names": list(rec.joint_names),
                "sensor_names": None,
            }.items()
        }
    }
    old = _recording(tmp_path / "old.mcap", meta, rec.t.tolist(), rec.q.tolist(), [], JOINT_NAMES)
    assert old.measured_joints is None and old.measured == JOINT_NAMES


def test_channels_find_the_unmeasured_and_the_dead(imported):
    channels = joint_channels(imported[True])
    assert channels.unmeasured == (NOT_IN_DEMO, UNMAPPED)
    assert channels.dead == (DEAD_JOINT,)
    assert channels.ranges[DEAD_JOINT] < DEAD_RANGE_RAD
    assert set(channels.used) == set(JOINT_NAMES) - {UNMAPPED, NOT_IN_DEMO, DEAD_JOINT}
    # a live joint is never taken for dead: the least-moving one is far above the tolerance
    live = [channels.ranges[j] for j in channels.used]
    assert min(live) > 10 * DEAD_RANGE_RAD


def test_info_names_the_dead_sensor_and_the_unmeasured_joint(tmp_path, imported, capsys):
    folder = tmp_path / "ds"
    folder.mkdir()
    for i, rec in enumerate(imported[True]):
        write_recording(folder / f"{rec.label}__{rec.subject}__{i:02d}.mcap", rec, frames_fn=None)
    assert main(["info", str(folder)]) == 0
    out = capsys.readouterr().out
    line = next(x for x in out.splitlines() if x.startswith("recognition uses"))
    assert "17 of 20 joints" in line
    assert f"unmeasured {NOT_IN_DEMO}, {UNMAPPED}" in line and f"deg) {DEAD_JOINT}" in line
    assert "dead sensors" in out and "dead" in out.split("dead sensors")[1]
    assert main(["info", str(folder), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)["joint_data"]
    assert doc["dead"] == [DEAD_JOINT] and doc["unmeasured"] == [NOT_IN_DEMO, UNMAPPED]
    assert doc["dead_sensors"] == ["dead"]


@pytest.mark.parametrize(
    "classifier,features", [("centres", "joints"), ("knn", "both"), ("centres", "fingertips")]
)
def test_evaluation_does_not_change_when_a_dead_channel_is_added(imported, classifier, features):
    spec = ModelSpec(n_clusters=4, classifier=classifier, features=features, combine="mean")
    clean, dead = imported[False], imported[True]
    assert not np.array_equal(clean[0].q, dead[0].q)  # the data do differ
    a = evaluate_recordings(clean, spec, "loo", baselines=("dtw",))
    b = evaluate_recordings(dead, spec, "loo", baselines=("dtw",))
    for ra, rb in zip(a.results, b.results, strict=True):
        assert ra.predicted == rb.predicted
    assert b.joints["dead"] == [DEAD_JOINT] and b.joints["unmeasured"] == [NOT_IN_DEMO, UNMAPPED]
    assert a.joints["used"] == b.joints["used"]
    # the distances themselves are the same, and would not be without the selection
    params = spec.model_params()
    args = ("loo", "mean", spec.norm, spec.n_steps, features)
    used = tuple(b.joints["used"])
    _, d_clean, _ = ts_held_out_distances(
        [recognition_view(r, used) for r in clean], params, *args, classifier=classifier
    )
    _, d_dead, _ = ts_held_out_distances(
        [recognition_view(r, used) for r in dead], params, *args, classifier=classifier
    )
    np.testing.assert_allclose(d_dead, d_clean, rtol=1e-12, atol=1e-12)
    _, d_raw, _ = ts_held_out_distances(dead, params, *args, classifier=classifier)
    assert np.abs(d_raw - d_clean).max() > 1e-6


def test_library_and_classify_use_the_same_joints(tmp_path, imported):
    spec = ModelSpec(n_clusters=4, classifier="knn", features="joints")
    answers = {}
    for with_dead, recs in imported.items():
        ws = Workspace.of_recordings(recs)
        library = ws.fit_all(spec)
        assert library.joints == ws.joint_channels().used
        assert DEAD_JOINT not in library.joints and UNMAPPED not in library.joints
        results = ws.classify(list(ws.recordings)[:6])
        assert all(tuple(r.to_dict()["joints_used"]) == library.joints for r in results)
        # saved and loaded, the library still knows its joints
        loaded = type(library).load(library.save(tmp_path / f"lib{with_dead}.json"))
        assert loaded.joints == library.joints
        answers[with_dead] = [(r.best, r.ranking.norms) for r in results]
    assert [a for a, _ in answers[False]] == [a for a, _ in answers[True]]
    for (_, na), (_, nb) in zip(answers[False], answers[True], strict=True):
        np.testing.assert_allclose(nb, na, rtol=1e-10)


def test_masking_holds_left_out_joints_at_zero_and_copies_only_when_needed(imported):
    rec = imported[True][0]
    used = tuple(j for j in JOINT_NAMES if j != DEAD_JOINT)
    view = recognition_view(rec, used)
    assert np.all(view.joint_angles([DEAD_JOINT]) == 0.0)
    assert np.array_equal(view.joint_angles(used), rec.joint_angles(used))
    clean = imported[False][0]  # its left-out joints are already 0 rad: no copy
    assert recognition_view(clean, used) is clean
    q = np.ones((3, len(JOINT_NAMES)))
    assert masked_joint_angles(q, JOINT_NAMES) is q


def test_a_dataset_of_one_recording_still_has_its_moving_joints(make_recording):
    rec = make_recording()
    assert joint_channels([rec]).used == JOINT_NAMES
    still = rec.replace(q=np.tile(rec.q[:1], (rec.n_samples, 1)))
    assert joint_channels([still]).dead == JOINT_NAMES
    with pytest.raises(ValueError, match="tolerance"):
        joint_channels([rec], tolerance=-1.0)
    assert math.isclose(DEAD_RANGE_RAD, math.radians(0.5))


def test_recording_refuses_measured_joints_it_does_not_carry(make_recording):
    from studio.errors import RecordingError

    with pytest.raises(RecordingError, match="not among the recording's joints"):
        make_recording(measured_joints=("index_mcp", "elbow"))
    rec = make_recording(measured_joints=("thumb_ip", "index_mcp"))
    assert rec.measured == ("index_mcp", "thumb_ip")  # model order


def test_load_dataset_keeps_measured_joints(tmp_path, imported):
    folder = tmp_path / "ds"
    folder.mkdir()
    rec = imported[True][0]
    write_recording(folder / "a__b__00.mcap", rec, frames_fn=None)
    (loaded,) = load_dataset(folder).recordings.values()
    assert loaded.measured == rec.measured


def test_shipped_maps_record_fed_and_coupled_joints_as_measured():
    from studio.gloves.library import load_glove_map

    cg18 = load_glove_map("cyberglove18")
    recorded = cg18.recorded_joints()
    assert "middle_abd" not in recorded  # the middle finger is the abduction reference
    assert {"index_dip", "middle_dip", "ring_dip", "pinkie_dip"} <= set(recorded)  # coupled
    assert not set(cg18.measured_joints()) & {"index_dip", "pinkie_dip"}  # no DIP sensor
    cg22 = load_glove_map("cyberglove22")
    assert set(cg22.recorded_joints()) == set(cg22.measured_joints())  # DIP sensors: no coupling
    raw = np.full((5, len(cg18.channels)), 100.0)
    from studio.recordings.from_glove import recording_from_raw

    rec = recording_from_raw(np.arange(5) * 0.01, raw, cg18, label="x")
    assert rec.measured == recorded and rec.measured_joints == recorded


def test_workspace_channels_follow_the_dataset(imported):
    ws = Workspace.of_recordings({f"r{i}": r for i, r in enumerate(imported[True])})
    assert ws.joint_channels() == joint_channels(imported[True])
    assert joint_channels([]).used == JOINT_NAMES  # an empty dataset hides nothing
    json.dumps(joint_channels([]).to_dict(), allow_nan=False)


def test_a_library_of_grasps_fitted_on_other_joints_says_to_refit(imported):
    from studio.errors import ParameterError

    ws = Workspace.of_recordings(imported[True])
    library = ws.fit_all(ModelSpec(n_clusters=4))
    label = library.labels[0]
    other = ws.explore(library.spec, label=label).primitive
    other.joints_ = JOINT_NAMES  # as if fitted before the dead sensor was found
    ws.add_to_library(other)
    with pytest.raises(ParameterError, match="fitted on different joints.*fit all grasps again"):
        ws.classify(list(ws.recordings)[:1])
