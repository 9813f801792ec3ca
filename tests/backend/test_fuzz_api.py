"""Schemathesis against the app's own OpenAPI schema: whatever it generates, no 5xx, and every
4xx carries a message."""

from __future__ import annotations

import pytest
import schemathesis
from hypothesis import HealthCheck, given, settings
from schemathesis.checks import not_a_server_error

from backend.app import create_app


@schemathesis.check
def four_hundreds_say_why(ctx, response, case) -> None:
    if 400 <= response.status_code < 500:
        detail = response.json().get("detail") if "json" in response.headers.get(
            "content-type", [""])[0] else None
        assert detail, f"{response.status_code} without a message: {response.text[:200]}"


@pytest.fixture(scope="module")
def api_schema(pictures, tmp_path_factory):
    import shutil

    from backend.settings import Settings

    data = tmp_path_factory.mktemp("fuzz") / "data"
    shutil.copytree(pictures, data)
    app = create_app(Settings(environment="test", secret_key="fuzz-secret-0123456789",
                              data_dir=data, database_url=f"sqlite:///{data / 'fuzz.db'}"))
    yield schemathesis.openapi.from_asgi("/openapi.json", app)
    app.state.engine.dispose()


EXAMPLES_PER_OPERATION = 25


def test_generated_requests_never_crash_the_server(api_schema):
    operations = [result.ok() for result in api_schema.get_all_operations()]
    assert len(operations) >= 10
    for operation in operations:

        @given(operation.as_strategy())
        @settings(max_examples=EXAMPLES_PER_OPERATION, deadline=None,
                  suppress_health_check=list(HealthCheck), database=None, derandomize=True)
        def exercise(case) -> None:
            response = case.call()
            case.validate_response(response, checks=[not_a_server_error, four_hundreds_say_why])

        exercise()
