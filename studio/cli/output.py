"""Printing for the command line: aligned tables, or one JSON document with ``--json``."""

from __future__ import annotations

import json
import sys
from collections.abc import Sequence
from typing import Any


def print_json(doc: Any) -> None:
    json.dump(doc, sys.stdout, indent=2, sort_keys=False)
    sys.stdout.write("\n")


def print_table(headers: Sequence[str], rows: Sequence[Sequence[Any]], title: str = "") -> None:
    """Print rows as an aligned text table (numbers right-aligned)."""
    cells = [[_fmt(c) for c in row] for row in rows]
    widths = [max([len(h)] + [len(r[i]) for r in cells]) for i, h in enumerate(headers)]
    numeric = [all(isinstance(row[i], (int, float)) for row in rows) for i in range(len(headers))]
    if title:
        print(title)

    def line(values):
        return "  ".join(
            v.rjust(w) if num else v.ljust(w)
            for v, w, num in zip(values, widths, numeric, strict=False)
        ).rstrip()

    print(line(headers))
    print("  ".join("-" * w for w in widths))
    for r in cells:
        print(line(r))


def _fmt(value: Any) -> str:
    if isinstance(value, float):
        return f"{value:.3f}" if abs(value) < 1e4 else f"{value:.4g}"
    return str(value)


IMAGE_SUFFIXES = (".png", ".svg", ".pdf", ".jpg", ".jpeg")


def check_image_path(path) -> None:
    """Refuse an image path matplotlib cannot write, before any long computation."""
    from pathlib import Path

    from studio.errors import ParameterError, choices

    suffix = Path(path).suffix.lower()
    if suffix not in IMAGE_SUFFIXES:
        raise ParameterError(
            f"{path}: unknown image type {suffix or '(none)'!r}; valid: {choices(IMAGE_SUFFIXES)}"
        )


def progress_bar(total: int, desc: str, enabled: bool = True):
    """A tqdm progress bar on stderr (disabled when not a terminal or with --json)."""
    from tqdm import tqdm

    enabled = enabled and sys.stderr.isatty()
    return tqdm(total=total, desc=desc, file=sys.stderr, disable=not enabled, leave=False)


def open_workspace(dataset, library=None):
    """A Workspace on a dataset folder for a command; every unreadable file is an error
    (FormatError naming the files), as a command must not silently fit on part of the data."""
    from studio.errors import FormatError
    from studio.workspace import Workspace

    ws = Workspace.open(dataset, library)
    errors = ws.store.load_errors
    if errors:
        listed = "; ".join(f"{name}: {msg}" for name, msg in sorted(errors.items())[:10])
        more = f" (and {len(errors) - 10} more)" if len(errors) > 10 else ""
        raise FormatError(f"{dataset}: {len(errors)} unreadable file(s): {listed}{more}")
    return ws
