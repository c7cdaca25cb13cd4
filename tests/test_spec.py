"""One definition of every model parameter: ModelSpec, the command line, the REST schema,
``/api/config`` and the model constructors all agree with ``studio.spec.PARAMS``."""

from __future__ import annotations

import argparse
import inspect
import json
from pathlib import Path

import pytest

from studio.errors import ParameterError
from studio.spec import PARAMS, ModelSpec, config_entry, spec_fields

REPO = Path(__file__).resolve().parents[1]


def test_spec_fields_defaults_and_table_agree():
    assert spec_fields() == tuple(p.name for p in PARAMS)
    spec = ModelSpec()
    for p in PARAMS:
        assert getattr(spec, p.name) == p.default, p.name
        p.check(p.default)  # every default lies within its own bounds


def test_time_cluster_model_defaults_are_the_specs():
    from studio.fuzzy import TimeClusterModel

    signature = inspect.signature(TimeClusterModel)
    for name, value in ModelSpec().model_params().items():
        assert signature.parameters[name].default == value, name
    TimeClusterModel(**ModelSpec().model_params())  # every model field is a constructor argument


@pytest.mark.parametrize("command", ["fit", "evaluate"])
def test_cli_options_are_generated_from_the_spec(command):
    from studio.cli.main import build_parser

    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    actions = {a.dest: a for a in sub.choices[command]._actions}
    for p in PARAMS:
        action = actions[f"spec_{p.name}"]
        assert action.option_strings == [p.option]
        shown = action.help % {}  # as argparse renders it ('%%' is a '%')
        assert p.help in shown and str(p.default) in shown
        assert (tuple(action.choices) if action.choices else ()) == p.options
    ns = parser.parse_args(
        [command, "sessions/demo", "--clusters", "7", "--method", "gk"]
        + (["--out", "x.json"] if command == "fit" else [])
    )
    from studio.cli.spec_options import spec_from_args

    assert spec_from_args(ns) == ModelSpec(n_clusters=7, method="gk")


def test_cli_classify_takes_the_recognition_options():
    from studio.cli.main import build_parser

    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    dests = {a.dest for a in sub.choices["classify"]._actions}
    wanted = {f"spec_{p.name}" for p in PARAMS if p.group == "recognition"}
    assert wanted <= dests and not {f"spec_{p.name}" for p in PARAMS} - wanted & dests


def test_every_command_help_formats():
    from studio.cli.main import build_parser

    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    for name, command in sub.choices.items():
        assert "--" in command.format_help(), name  # a '%' in a help text raised here


@pytest.fixture(scope="module")
def client(tmp_path_factory):
    from fastapi.testclient import TestClient

    from studio.server import create_app

    folder = tmp_path_factory.mktemp("empty-dataset")
    with TestClient(create_app(folder)) as c:
        yield c


def test_openapi_request_schema_is_the_spec(client):
    schemas = client.get("/openapi.json").json()["components"]["schemas"]
    for name in ("FitRequest", "FitAllRequest"):
        props = schemas[name]["properties"]
        for p in PARAMS:
            prop = props[p.field]
            assert prop["default"] == p.default and prop["description"] == p.help
            if p.options:
                assert tuple(prop["enum"]) == p.options
            else:
                low = prop.get("exclusiveMinimum") if p.low_open else prop.get("minimum")
                assert (low, prop["maximum"]) == (p.low, p.high), p.name


def test_api_config_is_the_spec(client):
    config = client.get("/api/config").json()
    assert config["parameters"] == json.loads(json.dumps([config_entry(p) for p in PARAMS]))
    assert config["defaults"] == {p.field: p.default for p in PARAMS}


def test_page_hard_codes_no_parameter_default():
    app = (REPO / "frontend_static" / "app.js").read_text()
    assert "?? 10" not in app and "?? 2)" not in app


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"n_clusters": 1}, r"c \(n_clusters\) must be in \[2, 30\], got 1"),
        ({"n_clusters": 2.5}, "must be an integer"),
        ({"m": 1.0}, r"m must be in \(1.0, 10.0\]"),
        ({"m": float("nan")}, "must be finite"),
        ({"method": "evil"}, "valid choices: 'fce', 'gk', 'fcm'"),
        ({"n_clusters": 20, "n_steps": 12}, "must not exceed n_steps = 12"),
        ({"alpha": "0.5"}, "alpha must be a number"),
    ],
)
def test_spec_refuses_bad_values_naming_the_bounds(changes, message):
    with pytest.raises(ParameterError, match=message):
        ModelSpec(**changes)


def test_spec_round_trips_and_reads_rest_names():
    spec = ModelSpec(n_clusters=12, method="gk", gamma=0.3, combine="pooled")
    assert ModelSpec.from_dict(json.loads(json.dumps(spec.to_dict()))) == spec
    assert ModelSpec.from_dict({"c": 12, "method": "gk", "gamma": 0.3, "combine": "pooled"}) == spec
    with pytest.raises(ParameterError, match="unknown model parameter 'clusters'"):
        ModelSpec.from_dict({"clusters": 3})
    with pytest.raises(ParameterError, match="version 9"):
        ModelSpec.from_dict({"spec_version": 9})
    assert spec.same_library(spec.replace(norm="fro", features="both"))
    assert not spec.same_library(spec.replace(n_clusters=11))
