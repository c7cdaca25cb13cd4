"""The examples/ scripts run, and use only the public API (``studio.__all__``)."""

from __future__ import annotations

import ast
import os
import socket
import subprocess
import sys
from pathlib import Path

import pytest

import studio

REPO = Path(__file__).resolve().parents[1]
EXAMPLES = REPO / "examples"
SCRIPTS = sorted(EXAMPLES.glob("[0-9][0-9]_*.py"))
TIMEOUT_S = 180  # each script takes well under 60 s alone; a loaded test machine is slower


def run_example(name: str, *args: str) -> str:
    """Run ``examples/<name>`` as a script from outside the repo; its stdout (exit code 0)."""
    script = EXAMPLES / name
    env = {**os.environ, "MPLBACKEND": "Agg"}
    proc = subprocess.run(
        [sys.executable, str(script), *args],
        capture_output=True,
        text=True,
        timeout=TIMEOUT_S,
        cwd=script.anchor,  # the default dataset is found from the script, not the cwd
        env=env,
    )
    assert proc.returncode == 0, f"{name} exited {proc.returncode}:\n{proc.stdout}\n{proc.stderr}"
    return proc.stdout


def loopback_bindable() -> bool:
    try:
        with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
            s.bind(("127.0.0.1", 0))
        return True
    except OSError:
        return False


# ------------------------------------------------------------------ the public API
def test_all_names_resolve() -> None:
    assert len(studio.__all__) == len(set(studio.__all__))
    for name in studio.__all__:
        assert getattr(studio, name) is not None, name
    assert set(studio.__all__) <= set(dir(studio))


def test_unknown_name_raises_attribute_error() -> None:
    with pytest.raises(AttributeError, match="no_such_name"):
        studio.no_such_name  # noqa: B018


def test_the_examples_are_there() -> None:
    names = [p.name for p in SCRIPTS]
    assert names == [
        "01_fit_and_classify.py",
        "02_tune_clusters_fig9.py",
        "03_replay_in_mujoco.py",
        "04_drive_server_over_rest.py",
    ]


@pytest.mark.parametrize("script", SCRIPTS, ids=lambda p: p.stem)
def test_example_uses_only_the_public_api(script: Path) -> None:
    """``import studio`` / ``from studio import X`` only, X and every ``studio.X`` in
    ``__all__``; a docstring, a typed ``main`` and the ``__main__`` guard."""
    tree = ast.parse(script.read_text(encoding="utf-8"), filename=str(script))
    public = set(studio.__all__)
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                top = alias.name.split(".")[0]
                if top == "studio":
                    assert alias.name == "studio" and alias.asname is None, (
                        f"{script.name}:{node.lineno}: import {alias.name} (use `import studio`)"
                    )
        elif isinstance(node, ast.ImportFrom) and node.module:
            if node.module.split(".")[0] == "studio":
                assert node.module == "studio" and node.level == 0, (
                    f"{script.name}:{node.lineno}: from {node.module} import ... "
                    "(only the top-level package is public)"
                )
                for alias in node.names:
                    assert alias.name in public, f"{script.name}: studio.{alias.name} not public"
        elif (
            isinstance(node, ast.Attribute)
            and isinstance(node.value, ast.Name)
            and node.value.id == "studio"
        ):
            assert node.attr in public, f"{script.name}:{node.lineno}: studio.{node.attr}"

    assert ast.get_docstring(tree), f"{script.name} has no docstring"
    mains = [n for n in tree.body if isinstance(n, ast.FunctionDef) and n.name == "main"]
    assert len(mains) == 1, f"{script.name} has no main()"
    assert ast.unparse(mains[0].returns) == "int"
    assert ast.unparse(mains[0].args.args[0].annotation) == "list[str] | None"
    assert 'if __name__ == "__main__":\n    raise SystemExit(main())' in script.read_text()


@pytest.mark.parametrize("script", SCRIPTS, ids=lambda p: p.stem)
def test_example_help(script: Path) -> None:
    out = run_example(script.name, "--help")
    assert out.startswith("usage:")


# ------------------------------------------------------------------ the scripts run
def test_01_fit_and_classify() -> None:
    out = run_example("01_fit_and_classify.py", "--classify", "2")
    assert "180 recordings, 15 grasps" in out
    assert "library: 15 grasps, c = 10" in out
    assert out.count("held out: the model of") == 2
    assert "confidence" in out
    assert "leave-one-out over 180 recordings: mean rate" in out


def test_02_tune_clusters_fig9(tmp_path: Path) -> None:
    png = tmp_path / "fig9.png"
    out = run_example("02_tune_clusters_fig9.py", "-c", "3", "10", "--out", str(png))
    assert "approximation c=3" in out and "approximation c=10" in out
    assert "spread (any c)" in out
    assert f"wrote Fig. 9 (c = 10) to {png}" in out
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # more clusters approximate the mean motion better, finger by finger
    rows = {line.split()[1]: line.split()[2:] for line in out.splitlines() if "approx" in line}
    assert all(float(a) > float(b) for a, b in zip(rows["c=3"], rows["c=10"], strict=True))


def test_03_replay_in_mujoco(tmp_path: Path) -> None:
    mcap = tmp_path / "cylinder.mcap"
    out = run_example("03_replay_in_mujoco.py", "--grasp", "cylinder", "--out", str(mcap))
    assert "object of 'cylinder': contact time per finger" in out
    for finger in ("index", "middle", "ring", "pinkie", "thumb"):
        assert f"  {finger} " in out
    assert "touched: " in out and "touched: none" not in out
    replayed = studio.read_recording(mcap)
    assert replayed.label == "cylinder" and replayed.q.shape[1] == 20


@pytest.mark.skipif(
    not loopback_bindable(), reason="cannot bind a TCP port on 127.0.0.1 for the studio server"
)
def test_04_drive_server_over_rest() -> None:
    out = run_example("04_drive_server_over_rest.py", "--recording", "hammer__op2__01")
    assert "POST /api/fit/all: 15 grasps fitted" in out
    assert "POST /api/classify hammer__op2__01: best" in out
    assert "held_out = True: held out: the model of hammer was refitted" in out
    assert "stopped the server" in out
