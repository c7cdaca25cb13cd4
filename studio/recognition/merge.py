"""Merged classes: similar grasps counted as one (the paper: (4, 5, 15), (10, 11), (8, 9))."""

from __future__ import annotations

from collections.abc import Iterable, Sequence

from studio.errors import ParameterError, choices

PAPER_GROUPS: tuple[tuple[str, ...], ...] = (
    ("hammer", "screwdriver", "penholder"),
    ("small_plane", "big_plane"),
    ("precision_sphere", "precision_cube"),
)
"""The paper's suggested merges, in the demo data's labels."""
DEMO_GROUPS: tuple[tuple[str, ...], ...] = PAPER_GROUPS
"""The merges the demo dataset suggests (``studio.demo.DEFAULT_MERGE_GROUPS``): the paper's."""


def parse_groups(text: str | None) -> tuple[tuple[str, ...], ...]:
    """Parse ``"a,b,c;d,e"`` (labels, groups separated by ``;``), or ``"paper"``, or ''/None."""
    if not text:
        return ()
    if text.strip() == "paper":
        return PAPER_GROUPS
    groups = []
    for part in text.split(";"):
        labels = tuple(s.strip() for s in part.split(",") if s.strip())
        if len(labels) >= 2:
            groups.append(labels)
        elif labels:
            raise ParameterError(f"merge group {part!r} needs at least two labels separated by ','")
    return tuple(groups)


class ClassMerger:
    """Maps grasp labels to class names; labels in one group share the class ``a+b+c``.

    Args:
        groups: groups of labels to merge.
        labels: every known label (the library's); groups must name only these.
    """

    def __init__(self, groups: Iterable[Sequence[str]], labels: Sequence[str]) -> None:
        known = set(labels)
        self.class_of: dict[str, str] = {label: label for label in labels}
        seen: set[str] = set()
        for group in groups:
            unknown = [g for g in group if g not in known]
            if unknown:
                raise ParameterError(
                    f"merge group names unknown grasp(s) {unknown}; "
                    f"grasps: {choices(sorted(known))}"
                )
            twice = seen.intersection(group)
            if twice:
                raise ParameterError(
                    f"grasp(s) {sorted(twice)} appear in more than one merge group"
                )
            seen.update(group)
            name = "+".join(group)
            for label in group:
                self.class_of[label] = name

    @property
    def classes(self) -> list[str]:
        """Class names, in the order of first appearance among the labels."""
        return list(dict.fromkeys(self.class_of.values()))

    def __call__(self, label: str) -> str:
        return self.class_of.get(label, label)
