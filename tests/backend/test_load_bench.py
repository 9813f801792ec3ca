"""The survey bench's open-loop load (tests/bench/survey_load.py) against the real service on
PostgreSQL: the bench's figures are only as good as its model of respondents, so the model is
checked here, briefly, where it can fail."""

from __future__ import annotations

import gc

from tests.bench.survey_load import (
    database,
    lost_and_duplicated,
    run_load,
    survey_open_loop,
    survey_server,
)


def test_the_open_loop_starts_respondents_ahead_and_stores_every_answer(tmp_path):
    with database("postgresql") as url:
        with survey_server(url, tmp_path) as server:
            seen = run_load(survey_open_loop(server.port, rate=60.0, seconds=2.0, seed=3,
                                             warmup_s=0.5))
        lost, duplicated = lost_and_duplicated(url, "answers", seen)
    assert (lost, duplicated) == (0, 0)
    assert seen.refused == 0
    assert seen.unready == 0, "at 60 answers/s every first answer finds a respondent started"
    assert len(seen.answer_latencies) == seen.measured > 60
    # every respondent drawn from the reserve was replaced by a start, timed on its own
    assert len(seen.start_latencies) > 0
    assert gc.isenabled()


def test_a_load_runs_without_the_collector_and_restores_it():
    async def collector_during_load() -> bool:
        return gc.isenabled()

    assert run_load(collector_during_load()) is False
    assert gc.isenabled()
