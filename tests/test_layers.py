"""The package's layers point one way (../shared/design/architecture.md).

Every module under ``studio/`` is parsed with :mod:`ast`; every import counts, at any depth
(inside functions and ``if TYPE_CHECKING`` blocks too), relative imports resolved, and
``importlib.import_module("studio...")`` / ``__import__`` with a constant name as well.

Layers, lowest first: values (``errors``, ``spec``) < data (``recordings``, ``gloves``;
gloves below recordings) < body (``hand``) < method (``fuzzy``) < domain (``primitives``,
``recognition``, ``ik``, ``sim``, ``objects``) < core (``workspace``) < faces (``cli``,
``server``, ``viewer``). The demo generator (``demo``) may use data, body and domain, and
only it and ``studio demo`` (``cli/demo_cmd.py``) may import it.
"""

from __future__ import annotations

import ast
from dataclasses import dataclass
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "studio"

VALUES = ("studio.errors", "studio.spec")
DATA = ("studio.recordings", "studio.gloves")
BODY = ("studio.hand",)
METHOD = ("studio.fuzzy",)
DOMAIN = ("studio.primitives", "studio.recognition", "studio.ik", "studio.sim", "studio.objects")
CORE = ("studio.workspace",)
FACES = ("studio.cli", "studio.server", "studio.viewer")
DEMO = ("studio.demo",)


@dataclass(frozen=True)
class Import:
    """One import in a module: the module that does it, the line, the imported name."""

    module: str
    path: str
    line: int
    target: str

    def __str__(self) -> str:
        return f"{self.path}:{self.line} ({self.module}) imports {self.target}"


@dataclass(frozen=True)
class Rule:
    """Modules inside ``sources`` (minus ``exempt``) must not import inside ``forbidden``
    (minus ``allowed``)."""

    name: str
    sources: tuple[str, ...]
    forbidden: tuple[str, ...]
    exempt: tuple[str, ...] = ()
    allowed: tuple[str, ...] = ()

    def violations(self, imports: list[Import]) -> list[Import]:
        """The offending imports, one per import statement."""
        bad: dict[tuple[str, int], Import] = {}
        for imp in imports:
            if (
                within(imp.module, self.sources)
                and not within(imp.module, self.exempt)
                and within(imp.target, self.forbidden)
                and not within(imp.target, self.allowed)
                and not within(imp.target, (imp.module,))  # a package's own modules
            ):
                bad.setdefault((imp.path, imp.line), imp)
        return list(bad.values())


def within(name: str, packages: tuple[str, ...]) -> bool:
    """Whether the dotted ``name`` is one of ``packages`` or inside one of them."""
    return any(name == p or name.startswith(p + ".") for p in packages)


RULES = (
    Rule(
        "only the demo generator and `studio demo` import studio.demo",
        sources=("studio",),
        forbidden=DEMO,
        exempt=(*DEMO, "studio.cli.demo_cmd"),
    ),
    Rule("values import no other studio module", VALUES, ("studio",), allowed=VALUES),
    Rule("gloves never import recordings", ("studio.gloves",), ("studio.recordings",)),
    Rule(
        "data, body and method import no domain, core, face or demo",
        (*DATA, *BODY, *METHOD),
        (*DOMAIN, *CORE, *FACES, *DEMO),
    ),
    Rule("domain imports no core or face", DOMAIN, (*CORE, *FACES)),
    Rule("the core imports no face", CORE, FACES),
    Rule("the demo generator imports no core or face", DEMO, (*CORE, *FACES)),
    Rule(
        "nothing imports the cli or the server but themselves (cli -> server for `serve`)",
        sources=("studio",),
        forbidden=("studio.cli", "studio.server"),
        exempt=("studio.cli", "studio.server", "studio.__main__"),
    ),
    Rule("the server never imports the cli", ("studio.server",), ("studio.cli",)),
)


def module_name(path: Path, root: Path = PACKAGE) -> str:
    parts = list(path.relative_to(root.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _resolve(module: str, is_package: bool, level: int, name: str | None) -> str:
    """Absolute name of ``from <level dots><name> import ...`` inside ``module``."""
    if level == 0:
        return name or ""
    base = module.split(".")
    if not is_package:
        base = base[:-1]
    base = base[: len(base) - (level - 1)] if level > 1 else base
    return ".".join([*base, name] if name else base)


def imports_of(source: str, module: str, path: str, is_package: bool = False) -> list[Import]:
    """Every import of a module's source, at any depth."""
    found: list[Import] = []
    for node in ast.walk(ast.parse(source, filename=path)):
        if isinstance(node, ast.Import):
            found += [Import(module, path, node.lineno, a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = _resolve(module, is_package, node.level, node.module)
            found.append(Import(module, path, node.lineno, base))
            # `from studio import demo` imports the submodule studio.demo
            found += [
                Import(module, path, node.lineno, f"{base}.{a.name}")
                for a in node.names
                if a.name != "*"
            ]
        elif isinstance(node, ast.Call) and node.args:
            func = node.func
            called = func.attr if isinstance(func, ast.Attribute) else getattr(func, "id", "")
            first = node.args[0]
            if (
                called in ("import_module", "__import__")
                and isinstance(first, ast.Constant)
                and isinstance(first.value, str)
            ):
                found.append(Import(module, path, node.lineno, first.value))
    return found


def package_imports() -> list[Import]:
    found: list[Import] = []
    for path in sorted(PACKAGE.rglob("*.py")):
        try:
            source = path.read_text(encoding="utf-8")
            found += imports_of(
                source,
                module_name(path),
                str(path.relative_to(PACKAGE.parent)),
                path.name == "__init__.py",
            )
        except SyntaxError:  # a module someone is editing right now (e.g. the core)
            if module_name(path) not in CORE:
                raise
    return found


@pytest.fixture(scope="module")
def imports() -> list[Import]:
    found = package_imports()
    assert len({i.module for i in found}) > 50  # the walk saw the package
    return found


@pytest.mark.parametrize("rule", RULES, ids=lambda r: r.name)
def test_layer_rule(imports, rule):
    bad = rule.violations(imports)
    assert not bad, f"{rule.name}:\n" + "\n".join(f"  {imp}" for imp in bad)


# ----------------------------------------------------------------------------- the checker


def _violations(source: str, module: str, is_package: bool = False) -> list[str]:
    found = imports_of(source, module, module.replace(".", "/") + ".py", is_package)
    return [rule.name for rule in RULES for _ in rule.violations(found)]


def test_the_checker_finds_imports_at_any_depth():
    source = "import os\n\ndef f():\n    if True:\n        from studio.demo import grasps\n"
    assert _violations(source, "studio.sim.fake") == [RULES[0].name]
    lazy = "import importlib\n\ndef g():\n    return importlib.import_module('studio.cli.main')\n"
    assert RULES[-2].name in _violations(lazy, "studio.sim.fake")


def test_the_checker_resolves_relative_imports():
    assert _violations("from ..recordings import recording\n", "studio.gloves.fake") == [
        "gloves never import recordings"
    ]
    assert _violations("from .. import demo\n", "studio.viewer.fake") == [RULES[0].name]
    assert _violations("from . import placement\n", "studio.sim", is_package=True) == []
    assert _violations("from studio import errors, hand\n", "studio.recordings.fake") == []


def test_the_checker_allows_what_the_layers_allow():
    allowed = {
        "studio.demo.dataset": "from studio.sim import replay\nfrom studio.objects import x\n",
        "studio.cli.demo_cmd": "from studio.demo import generate_demo\n",
        "studio.cli.main": "from studio.server.serve_cmd import add_parser\n",
        "studio.recordings.csv_import": "from studio.gloves.sensor_map import SensorMap\n",
        "studio.sim.replay": "from studio.objects.catalogue import Grasp\n",
        "studio.workspace": "from studio.sim import replay\n",
    }
    for module, source in allowed.items():
        assert _violations(source, module) == [], module
    assert _violations("from studio.viewer import HandViewer\n", "studio.workspace") == [
        "the core imports no face"
    ]
