"""Command-line options generated from :data:`studio.spec.PARAMS` (one definition)."""

from __future__ import annotations

import argparse
from collections.abc import Iterable

from studio.spec import PARAMS, ModelSpec, Param


def _help(p: Param) -> str:
    where = f"; {p.only_for} only" if p.only_for else ""
    text = f"{p.help} ({p.range_text()}{where}; default {p.default})"
    return text.replace("%", "%%")  # argparse formats help with %: "99 %" is not a field


def add_spec_options(
    parser: argparse.ArgumentParser, groups: Iterable[str] = ("model", "library", "recognition")
) -> None:
    """Add one option per ModelSpec parameter of ``groups`` (``--clusters``, ``--m``, ...).

    Options left out stay at the spec's default; each is checked by ``ModelSpec`` itself,
    so a bad value gets the spec's message (bounds, valid choices).
    """
    titles = {
        "model": "model (the TS model of each finger)",
        "library": "library (how demonstrations make one primitive)",
        "recognition": "recognition",
    }
    wanted = tuple(groups)
    for group in wanted:
        g = parser.add_argument_group(titles[group])
        for p in PARAMS:
            if p.group != group:
                continue
            kwargs: dict = {"dest": f"spec_{p.name}", "default": None, "help": _help(p)}
            if p.options:
                kwargs["choices"] = p.options
            else:
                kwargs["type"] = p.kind
                kwargs["metavar"] = p.kind.__name__.upper()
            g.add_argument(p.option, **kwargs)


def spec_from_args(args: argparse.Namespace, base: ModelSpec | None = None) -> ModelSpec:
    """The ModelSpec the options describe (unset ones from ``base``, else the defaults)."""
    changes = {
        p.name: getattr(args, f"spec_{p.name}")
        for p in PARAMS
        if getattr(args, f"spec_{p.name}", None) is not None
    }
    return (base or ModelSpec()).replace(**changes)
