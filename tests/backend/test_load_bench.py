"""The survey bench's open-loop load (tests/bench/survey_load.py) against the real service on
PostgreSQL: the bench's figures are only as good as its model of respondents, so the model is
checked here, briefly, where it can fail."""

from __future__ import annotations

import gc

from tests.bench.interleaved import interleaved_against
from tests.bench.survey_load import (
    BARE_PATH,
    BLOCKING_PATH,
    bare_saturated,
    bare_server,
    database,
    lost_and_duplicated,
    run_load,
    survey_open_loop,
    survey_server,
)


def test_the_open_loop_starts_respondents_ahead_and_stores_every_answer(tmp_path):
    with database("postgresql") as url:
        with survey_server(url, tmp_path) as server:
            # a warm-up of at most a dozen arrivals draws at most a dozen respondents, fewer
            # than 180 answers need: some are drawn, and their replacements timed, measured
            seen = run_load(survey_open_loop(server.port, rate=60.0, seconds=3.0, seed=3,
                                             warmup_s=0.2))
        lost, duplicated = lost_and_duplicated(url, "answers", seen)
    assert (lost, duplicated) == (0, 0)
    assert seen.refused == 0
    assert seen.unready == 0, "at 60 answers/s every first answer finds a respondent started"
    assert len(seen.answer_latencies) == seen.measured > 90
    # every respondent drawn from the reserve was replaced by a start, timed on its own
    assert len(seen.start_latencies) > 0
    assert gc.isenabled()


def test_a_load_runs_without_the_collector_and_restores_it():
    async def collector_during_load() -> bool:
        return gc.isenabled()

    assert run_load(collector_during_load()) is False
    assert gc.isenabled()


def test_both_bare_references_store_every_answer_they_acknowledge():
    for path in (BARE_PATH, BLOCKING_PATH):
        with database("postgresql") as url:
            with bare_server(url) as server:
                seen = run_load(bare_saturated(server.port, clients=4, seconds=0.5, path=path))
            assert seen.refused == 0
            assert len(seen.acked) > 20, path
            assert lost_and_duplicated(url, "bare_answers", seen) == (0, 0), path


def test_sides_take_every_place_in_turn_and_share_our_samples():
    calls: list[str] = []

    def side(name: str, value: float):
        return name, lambda: calls.append(name) or value

    against_a, against_b = interleaved_against("figure", "unit", side("ours", 8.0),
                                               [side("a", 10.0), side("b", 4.0)], rounds=3)
    assert calls == ["ours", "a", "b", "a", "b", "ours", "b", "ours", "a"]
    assert against_a.ours is against_b.ours and against_a.ours.values == [8.0] * 3
    assert against_a.ratios == [0.8] * 3 and against_b.median_ratio == 2.0
    assert "against b" in against_b.figure and "against" not in against_a.figure
