"""Shared test fixtures."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from studio.hand.joints import JOINT_NAMES
from studio.recordings.recording import Recording

REPO = Path(__file__).resolve().parents[1]
SHARED_DATA = REPO.parent / "shared" / "data"


def shared_file(*parts: str) -> Path:
    """A file of ../shared/data, or skip the test with the reason."""
    path = SHARED_DATA.joinpath(*parts)
    if not path.exists():
        pytest.skip(
            f"real glove data not available: {path} is absent (it lives beside the repo, not in it)"
        )
    return path


@pytest.fixture
def make_recording():
    """Factory for small valid recordings with seeded random content."""

    def make(n: int = 40, seed: int = 0, raw: bool = True, **meta) -> Recording:
        rng = np.random.default_rng(seed)
        t = 0.5 + np.cumsum(rng.uniform(0.005, 0.02, n))
        q = rng.uniform(-0.2, 1.2, (n, len(JOINT_NAMES)))
        fields = dict(label="cylinder", subject="op1", demo_index=2, glove="test", source="unit")
        fields.update(meta)
        if raw:
            fields["raw"] = rng.integers(0, 256, (n, 3)).astype(float)
            fields["sensor_names"] = ("a", "b", "c")
        return Recording(t=t, q=q, **fields)

    return make
