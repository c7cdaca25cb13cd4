"""Read a recording's label, subject and demonstration number from its file name by a rule.

A rule such as ``{label}_{subject}_{n}`` is matched against the whole file name without its
extension: ``{label}`` and ``{subject}`` stand for any text (the shortest that lets the
rest match), ``{n}`` for a run of digits (the demonstration index), and everything else
must be as written. ``cylinder_anna_3.csv`` then gives label ``cylinder``, subject
``anna``, demonstration 3. The page's upload dialog reads names by the same rule
(``frontend_static/dataset_edits.js``).
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from studio.errors import ParameterError, choices

PARTS = ("label", "subject", "n")
MAX_RULE = 120
"""Longest rule [characters]."""
_PLACEHOLDER = re.compile(r"\{([^{}]*)\}")


@dataclass(frozen=True)
class NameRule:
    """A parsed rule: its text, the parts it names (in order) and the pattern."""

    text: str
    parts: tuple[str, ...]
    pattern: re.Pattern[str]

    def read(self, file_name: str) -> dict[str, str | int] | None:
        """``{part: value}`` read from ``file_name`` (``n`` as an int), or None when the
        name does not follow the rule."""
        stem = file_name.rsplit(".", 1)[0] if "." in file_name.lstrip(".") else file_name
        match = self.pattern.fullmatch(stem)
        if match is None:
            return None
        got: dict[str, str | int] = dict(zip(self.parts, match.groups(), strict=True))
        if "n" in got:
            got["n"] = int(got["n"])
        return got


def parse_rule(text: str) -> NameRule:
    """The rule ``text`` ready to read names; ParameterError saying what is wrong with it."""
    if len(text) > MAX_RULE:
        raise ParameterError(f"name_rule has {len(text)} characters; at most {MAX_RULE}")
    pieces, parts, last = [], [], 0
    for m in _PLACEHOLDER.finditer(text):
        name = m.group(1).strip()
        if name not in PARTS:
            raise ParameterError(
                f"name_rule {text!r} has an unknown part {{{m.group(1)}}}; valid parts: "
                f"{choices('{' + p + '}' for p in PARTS)}"
            )
        if name in parts:
            raise ParameterError(f"name_rule {text!r} names {{{name}}} twice")
        pieces.append(re.escape(text[last : m.start()]))
        pieces.append(r"(\d+)" if name == "n" else r"(.+?)")
        parts.append(name)
        last = m.end()
    pieces.append(re.escape(text[last:]))
    if "label" not in parts and "subject" not in parts:
        raise ParameterError(
            f"name_rule {text!r} names neither {{label}} nor {{subject}}, e.g. "
            "{label}_{subject}_{n}"
        )
    return NameRule(text, tuple(parts), re.compile("".join(pieces), re.DOTALL))
