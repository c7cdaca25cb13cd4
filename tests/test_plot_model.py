"""``studio plot-model`` (the paper's Fig. 9): the model drawn and the centres drawn with it."""

import json
from pathlib import Path

import numpy as np
import pytest

from studio.cli.main import main
from studio.cli.plot_cmd import drawn_centres, plural
from studio.primitives import GraspLibrary, GraspPrimitive
from studio.primitives.library import KinematicsCache
from studio.recordings.dataset import load_dataset
from studio.recordings.mcap_io import read_recording
from studio.spec import ModelSpec

DEMO = Path(__file__).resolve().parents[1] / "sessions" / "demo"
SPEC = ModelSpec(n_clusters=6)


@pytest.fixture(scope="module")
def penholder(tmp_path_factory):
    """A dataset of the 12 penholder demonstrations and a library fitted on them."""
    folder = tmp_path_factory.mktemp("plot")
    data = folder / "ds"
    data.mkdir()
    for p in sorted(DEMO.glob("penholder__*.mcap")):
        (data / p.name).write_bytes(p.read_bytes())
    recs = list(load_dataset(data).recordings.values())
    lib = GraspLibrary.from_recordings(recs, SPEC)
    return data, lib.save(folder / "lib.json"), recs


def test_plural():
    assert plural(1, "demonstration") == "1 demonstration"
    assert plural(12, "demonstration") == "12 demonstrations"


def test_the_centres_drawn_are_those_recognition_uses(penholder):
    _, _, recs = penholder
    cache = KinematicsCache()
    for combine in ("mean", "pooled"):
        prim = GraspPrimitive("penholder", SPEC.replace(combine=combine)).fit(recs, cache)
        times, centres, what = drawn_centres(prim)
        np.testing.assert_array_equal(centres, prim.centers_)
        assert times.shape == (5, 6) and np.all(np.diff(times, axis=1) > 0)
        assert "used for recognition" in what and "12" in what
        if combine == "mean":  # V's rows sit at the mean of the demonstrations' time centres
            np.testing.assert_allclose(times, prim.demo_time_centers_.mean(axis=0))
            assert "mean of the 12" in what
        # and near the time centres of the model drawn (fitted on the mean trajectory)
        assert np.abs(times - prim.fingertip_model_.time_centers_).max() < 1.0
    one = GraspPrimitive("penholder", SPEC).fit(recs[:1], cache)
    times, centres, what = drawn_centres(one)
    np.testing.assert_allclose(times, one.fingertip_model_.time_centers_, atol=1e-6)
    np.testing.assert_allclose(centres, one.demo_centers_[0])
    assert "the demonstration's" in what


def test_plot_model_draws_the_library_model_or_the_recordings_own(penholder, tmp_path, capsys):
    data, lib, recs = penholder
    png = tmp_path / "fig9.png"
    argv = ["plot-model", str(lib), "--grasp", "penholder", "--out", str(png), "--json"]
    assert main([*argv, "--data", str(data)]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert png.stat().st_size > 20_000
    assert doc["originals"] == 12 and doc["comparison"] is None
    assert doc["model"]["source"] == "library" and doc["model"]["demonstrations"] == 12
    assert doc["model"]["n_clusters"] == 6 and doc["model"]["method"] == "fce"
    assert doc["centres"]["time_offset_max"] < 1.0

    one = sorted(data.glob("*.mcap"))[0]
    png.unlink()
    assert main([*argv, "--recording", str(one)]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert png.exists() and doc["originals"] == 1
    assert doc["model"] == {
        "source": "recording",
        "recordings": [str(one)],
        "demonstrations": 1,
        "n_clusters": 6,
        "method": "fce",
        "combine": "mean",
    }
    assert doc["comparison"] == {"source": "library", "demonstrations": 12}
    # the recording's own model: its centres are its own clustering's, on its time centres
    assert doc["centres"]["time_offset_max"] < 1e-6
    own = GraspPrimitive("penholder", SPEC).fit([read_recording(one)], KinematicsCache())
    assert doc["centres"]["what"] == drawn_centres(own)[2]
    assert "the demonstration's" in doc["centres"]["what"]
