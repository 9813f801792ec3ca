"""The survey bench's open-loop load (tests/bench/survey_load.py) against the real service on
PostgreSQL: the bench's figures are only as good as its model of respondents, so the model is
checked here, briefly, where it can fail."""

from __future__ import annotations

import argparse
import asyncio
import gc

import pytest

from tests.bench.survey_load import (
    START_RESERVE,
    database,
    lost_and_duplicated,
    run_load,
    saturated,
    survey_open_loop,
    survey_server,
)
from tests.bench.time_slices import Turns, take_turns

pytestmark = pytest.mark.serial  # it loads the cores to saturation on purpose


def test_the_open_loop_starts_respondents_ahead_and_stores_every_answer(tmp_path):
    with database("postgresql") as url:
        with survey_server(url, tmp_path) as server:
            # a second of warm-up: the fresh server's first requests took 100-150 ms
            seen = run_load(survey_open_loop(server.port, rate=60.0, seconds=2.0, seed=3,
                                             warmup_s=1.0))
            # without a warm-up every start is measured: the reserve's, at the outset
            timed = run_load(survey_open_loop(server.port, rate=60.0, seconds=0.5, seed=4))
        lost, duplicated = lost_and_duplicated(url, "answers", seen)
        assert lost_and_duplicated(url, "answers", timed) == (0, duplicated)
    assert (lost, duplicated) == (0, 0)
    assert seen.refused == timed.refused == 0
    assert seen.unready == 0, "at 60 answers/s every first answer finds a respondent started"
    assert len(seen.answer_latencies) == seen.measured > 60
    # the reserve was started ahead, and each start timed on its own from its launch
    assert len(timed.start_latencies) >= START_RESERVE
    assert gc.isenabled()


def test_a_load_runs_without_the_collector_and_restores_it():
    async def collector_during_load() -> bool:
        return gc.isenabled()

    assert run_load(collector_during_load()) is False
    assert gc.isenabled()


def test_the_saturated_sides_take_turns_and_store_every_answer():
    """Four sides, two rounds of short turns: each side has a rate per turn, and the report
    says nothing was lost, duplicated or reset."""
    args = argparse.Namespace(clients=4, slices=2, slice_s=0.3)
    lines = saturated("postgresql", args)
    report = "\n".join(lines)
    for line in lines[:3]:  # the three comparisons: ours and a reference, a rate per turn
        sides = [row for row in line.splitlines() if "n=2)" in row]
        assert len(sides) == 2, line
    for side in ("survey", "bare insert", "bare insert, blocking",
                 "survey, each answer its own statement"):
        assert f"  - {side}" in report
    assert report.count("lost 0, duplicated 0; 0 reset") == 4, report


def test_turns_run_one_side_at_a_time_and_drain_it_before_the_next():
    in_flight = {"a": 0, "b": 0}
    overlaps: list[tuple[str, dict]] = []
    done = {"a": 0, "b": 0}
    sides = [Turns(name, lambda name=name: done[name]) for name in done]

    async def client(side: Turns) -> None:
        while True:
            async with side.step() as going:
                if not going:
                    return
                if any(n for other, n in in_flight.items() if other != side.name):
                    overlaps.append((side.name, dict(in_flight)))
                in_flight[side.name] += 1
                await asyncio.sleep(0.004)
                in_flight[side.name] -= 1
                done[side.name] += 1

    async def compared() -> None:
        await asyncio.gather(*(client(side) for side in sides for _ in range(3)),
                             take_turns(sides, rounds=3, slice_s=0.05))

    asyncio.run(compared())
    assert overlaps == [], "a side sent while another's requests were in flight"
    for side in sides:
        assert len(side.rates) == 3 and all(rate > 0 for rate in side.rates), side.rates
