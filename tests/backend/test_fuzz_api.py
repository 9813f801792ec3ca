"""Schemathesis against the app's own OpenAPI schema, with every check it has (no 5xx, every
status and response body as documented, valid requests accepted, invalid ones refused) and
every 4xx carrying a message; as a researcher, as a respondent and as nobody."""

from __future__ import annotations

import shutil

import pytest
import schemathesis
from fastapi.testclient import TestClient
from hypothesis import HealthCheck, given, settings

from backend.app import create_app
from backend.settings import Settings
from tests.backend.conftest import LOOPBACK_SESSION_LIMIT
from tests.backend.helpers import TIER1, researcher_of, start

EMAIL, PASSWORD = "fuzz@example.org", "a long fuzzing password"
EXAMPLES_PER_OPERATION = 50
"""Per operation and identity (at most; small schemas have fewer distinct requests): some 1,600
requests, about 25 s."""
STATEFUL_EXAMPLES = 25
"""Sequences of linked calls per identity (each a few steps long)."""
ENDS_THE_SESSION = {"POST /api/auth/logout", "POST /api/session/withdraw"}
"""Run last for each identity: after them its cookie opens nothing."""


@schemathesis.check
def four_hundreds_say_why(ctx, response, case) -> None:
    if 400 <= response.status_code < 500:
        detail = response.json().get("detail") if "json" in response.headers.get(
            "content-type", [""])[0] else None
        assert detail, f"{response.status_code} without a message: {response.text[:200]}"


@pytest.fixture(scope="module")
def fuzzed(pictures, recorded_runs, tmp_path_factory):
    """The app with replays imported, its schema, and each identity's cookies."""
    data = tmp_path_factory.mktemp("fuzz") / "data"
    shutil.copytree(pictures, data)
    config = Settings(environment="test", secret_key="fuzz-secret-0123456789", data_dir=data,
                      database_url=f"sqlite:///{data / 'fuzz.db'}",
                      session_starts_per_minute=LOOPBACK_SESSION_LIMIT)
    app = create_app(config)
    researcher = researcher_of(app, config, recorded_runs, EMAIL, PASSWORD)
    respondent = TestClient(app)
    start(respondent)
    assert respondent.post("/api/tier1", json=TIER1).status_code == 200
    identities = {"researcher": dict(researcher.cookies), "respondent": dict(respondent.cookies),
                  "nobody": {}}
    yield schemathesis.openapi.from_asgi("/openapi.json", app), identities
    app.state.engine.dispose()


def exercise(operation, cookies: dict, cases: list) -> None:
    """Up to ``EXAMPLES_PER_OPERATION`` generated requests to ``operation``, each checked."""

    @given(operation.as_strategy())
    @settings(max_examples=EXAMPLES_PER_OPERATION, deadline=None,
              suppress_health_check=list(HealthCheck), database=None, derandomize=True)
    def one(case) -> None:
        cases.append(case)
        case.call_and_validate(cookies=cookies, additional_checks=[four_hundreds_say_why])

    one()


def test_generated_requests_pass_every_check(fuzzed):
    api_schema, identities = fuzzed
    operations = sorted((result.ok() for result in api_schema.get_all_operations()),
                        key=lambda o: o.label in ENDS_THE_SESSION)
    assert len(operations) >= 10
    cases: list = []
    failures = []
    for who, cookies in identities.items():
        for operation in operations:
            try:
                exercise(operation, cookies, cases)
            except (AssertionError, BaseExceptionGroup) as exc:  # every failing operation
                failures.append(f"== {who} {operation.label}: {str(exc)[:1500]}")
    print(f"{len(cases)} generated requests")
    assert not failures, "\n".join(failures)
    assert len(cases) >= 10 * len(identities)


def test_linked_requests_pass_every_check(fuzzed):
    """Stateful: sequences that feed one response's ids into the next request (the links
    schemathesis infers from the schema, e.g. a replay listed by /api/replays fetched by its id),
    every response checked, as each identity."""
    api_schema, identities = fuzzed
    machine = api_schema.as_state_machine()
    links = [name for name in dir(machine) if "__GET_api_replays_replay_id_" in name]
    assert links, "the schema links the replay list to the replay"
    for cookies in identities.values():

        class Linked(machine):  # type: ignore[misc, valid-type]
            identity = cookies

            def get_call_kwargs(self, case):
                return {"cookies": self.identity}

            def validate_response(self, response, case, additional_checks=(), **kwargs):
                case.validate_response(response,
                                       additional_checks=[four_hundreds_say_why])

        Linked.run(settings=settings(max_examples=STATEFUL_EXAMPLES, deadline=None,
                                     stateful_step_count=6, database=None,
                                     suppress_health_check=list(HealthCheck)))
