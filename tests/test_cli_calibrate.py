"""`studio calibrate`: flat-hand and fist CSVs -> a subject's sensor map that imports right."""

import json

import numpy as np

from studio.cli.main import main
from studio.gloves.calibration import FIST_POSE
from studio.gloves.library import load_glove_map
from studio.gloves.sensor_map import SensorMap
from studio.hand.joints import JOINT_NAMES


def write_raw_csv(path, sensor_map, raw):
    header = ["time", *sensor_map.sensor_names]
    rows = [",".join(header)] + [
        ",".join([f"{k / 50:.3f}"] + [repr(float(v)) for v in row]) for k, row in enumerate(raw)
    ]
    path.write_text("\n".join(rows) + "\n")


def calibrate_args(folder, out):
    """``studio calibrate`` on flat.csv and fist.csv in ``folder`` with the cyberglove18 map."""
    flat, fist = str(folder / "flat.csv"), str(folder / "fist.csv")
    return ["calibrate", "--map", "cyberglove18", "--flat", flat, "--fist", fist, "--out", str(out)]


def test_calibrate_recovers_a_subjects_gains(tmp_path, capsys):
    nominal = load_glove_map("cyberglove18")
    # this subject's glove reads 20 % more counts per radian and 5 counts higher than nominal
    subject = SensorMap.from_dict(
        {
            **nominal.to_dict(),
            "channels": [
                {**ch, "gain": ch["gain"] / 1.2, "offset": ch["offset"] - 5 * ch["gain"] / 1.2}
                if "joint" in ch
                else ch
                for ch in nominal.to_dict()["channels"]
            ],
        }
    )
    fist_q = np.array([[FIST_POSE.get(j, 0.0) for j in JOINT_NAMES]] * 10)
    write_raw_csv(tmp_path / "flat.csv", nominal, subject.invert(np.zeros((10, 20))))
    write_raw_csv(tmp_path / "fist.csv", nominal, subject.invert(fist_q))
    out = tmp_path / "anna.json"
    code = main([*calibrate_args(tmp_path, out), "--json"])
    assert code == 0
    doc = json.loads(capsys.readouterr().out)
    mcp = next(c for c in doc["channels"] if c["joint"] == "index_mcp")
    np.testing.assert_allclose(mcp["gain"], mcp["nominal_gain"] / 1.2, rtol=1e-6)
    fitted = SensorMap.from_file(out)
    q = np.linspace(0, 1, 20)[:, None] * fist_q[0]
    np.testing.assert_allclose(
        fitted.apply(subject.invert(q))[:, JOINT_NAMES.index("index_pip")],
        q[:, JOINT_NAMES.index("index_pip")],
        atol=1e-9,
    )


def test_calibrate_flat_channel_is_a_clear_error(tmp_path, capsys):
    nominal = load_glove_map("cyberglove18")
    same = nominal.invert(np.zeros((5, 20)))
    write_raw_csv(tmp_path / "flat.csv", nominal, same)
    write_raw_csv(tmp_path / "fist.csv", nominal, same)
    code = main(calibrate_args(tmp_path, tmp_path / "x.json"))
    assert code == 2
    err = capsys.readouterr().err
    assert "does not change between the flat hand and the fist" in err and "thumb_rotation" in err
    assert not (tmp_path / "x.json").exists()
