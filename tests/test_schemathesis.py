"""Property-based fuzzing of the REST API from its own OpenAPI spec (schemathesis).

Every operation of ``create_app``'s spec gets generated requests, valid ones and invalid
ones (positive and negative data), and every answer goes through all of schemathesis's
checks: no 5xx, the status code listed in the spec for that operation, the content type
and body matching the documented schema, invalid data refused... A failure names the
operation and the request that broke it.

The app runs on a small copy of a few demo recordings (sessions/demo is never touched),
with a small work budget so that generated fits stay quick (a larger one is a documented
400). ``STUDIO_FUZZ_EXAMPLES`` sets the examples per operation and mode (default 8, about
half a minute; .ci/run sets 100, about two minutes).
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import pytest
import schemathesis
from hypothesis import HealthCheck, given, settings
from hypothesis.errors import Unsatisfiable
from schemathesis import GenerationMode

from studio.server import create_app
from studio.server.routes_viewer import viewer_extension

DEMO = Path(__file__).resolve().parents[1] / "sessions" / "demo"
GRASPS = ("cylinder", "hammer")
EXAMPLES = int(os.environ.get("STUDIO_FUZZ_EXAMPLES", "8"))
FUZZ_MAX_WORK = 300_000
"""Work budget of the fuzzed app: a generated fit beyond it is a (documented) 400."""
CONFIG = """
[checks.not_a_server_error]
# 503 is a documented answer (the work pool full, the 3D viewer disabled); where an
# operation does not list it, status_code_conformance still fails it. Any other 5xx fails.
expected-statuses = ["2xx", "3xx", "4xx", "503"]

[checks.positive_data_acceptance]
# A request can fit the schema and still be bad input the schema cannot describe: an
# uploaded file that is not a recording, a fit over the work budget, a library without
# models to classify with (400); an unknown id (404); a name taken or owned by another
# session (409); a rule across fields that JSON Schema cannot state, such as c <= n_steps
# or "label or recording_ids" (422); the work pool full (503). All are documented answers
# of their operation.
expected-statuses = ["2xx", "400", "404", "409", "422", "503"]
"""


@pytest.fixture(scope="module")
def api(tmp_path_factory):
    """The OpenAPI schema of an app on two demonstrations of two grasps (a tmp copy)."""
    root = tmp_path_factory.mktemp("fuzz")
    data = root / "data"
    data.mkdir()
    for grasp in GRASPS:
        for path in sorted(DEMO.glob(f"{grasp}__op1__0*.mcap"))[:2]:
            shutil.copy(path, data / path.name)
    app = create_app(
        data,
        extensions=[viewer_extension(enabled=False)],  # its routes, without a viser server
        sessions_dir=root / "saved",
        max_work=FUZZ_MAX_WORK,
        queue=64,
    )
    config = schemathesis.Config.from_str(CONFIG)
    return schemathesis.openapi.from_asgi("/openapi.json", app, config=config)


def fuzz(operation, mode: GenerationMode, calls: list[int]) -> str | None:
    """Run the generated cases of one operation; the first failure's report, else None.

    An operation whose parameters are all free strings has no invalid data to generate
    (Unsatisfiable in the negative mode): nothing to run, not a failure.
    """

    @settings(
        max_examples=EXAMPLES,
        deadline=None,
        database=None,
        derandomize=True,  # the same requests on every run: a failure reproduces
        suppress_health_check=list(HealthCheck),
    )
    @given(case=operation.as_strategy(generation_mode=mode))
    def run(case) -> None:
        calls.append(1)
        case.call_and_validate()

    try:
        run()
    except Unsatisfiable:
        return None
    except (Exception, BaseExceptionGroup) as exc:  # noqa: BLE001 - reported per operation
        return f"{operation.label} ({mode.value}): {type(exc).__name__}: {str(exc)[:3000]}"
    return None


def test_every_operation_passes_every_check(api):
    operations = [result.ok() for result in api.get_all_operations()]
    assert len(operations) >= 20, [op.label for op in operations]
    calls: list[int] = []
    failures = [
        report
        for operation in operations
        for mode in (GenerationMode.POSITIVE, GenerationMode.NEGATIVE)
        if (report := fuzz(operation, mode, calls)) is not None
    ]
    assert not failures, "\n\n".join(failures)
    assert len(calls) >= EXAMPLES * len(operations)  # every operation was exercised
    print(f"schemathesis: {len(calls)} requests over {len(operations)} operations, 0 failures")
