"""Loads that take turns in short slices on servers that stay up, so that a comparison's sides
run seconds apart, not minutes.

This machine's speed changes by about 2x between benches and within one (a fixed CPU loop
took 15 ms before a bench and 29 ms after it), in spells lasting from seconds to minutes. Runs
of 10 s on a fresh server each, in turn, leave a spell time to favour one side: pairs of one
bench ranged 0.58-0.99. Slices of a second or two, rotated, share nearly every spell between
the sides, and each side's servers stay warm between its turns.
"""

from __future__ import annotations

import asyncio
import time
from collections.abc import AsyncIterator, Callable
from contextlib import AbstractContextManager, asynccontextmanager, nullcontext
from dataclasses import dataclass, field


@dataclass
class Turns:
    """One side's load: its clients send only while its turn is on. ``done`` counts what the
    side has acknowledged so far (its answers)."""

    name: str
    done: Callable[[], int]
    on: asyncio.Event = field(default_factory=asyncio.Event)
    idle: asyncio.Event = field(default_factory=asyncio.Event)
    in_flight: int = 0
    stopped: bool = False
    rates: list[float] = field(default_factory=list)
    """Per measured slice: what was acknowledged / the slice's seconds (its drain included)."""

    def __post_init__(self) -> None:
        self.idle.set()

    @asynccontextmanager
    async def step(self) -> AsyncIterator[bool]:
        """Wait for this side's turn, then hold it open while the step (one request, or a
        respondent's start) runs; yields False once the comparison is over."""
        await self.on.wait()
        self.in_flight += 1
        self.idle.clear()
        try:
            yield not self.stopped
        finally:
            self.in_flight -= 1
            if not self.in_flight:
                self.idle.set()


async def take_turns(sides: list[Turns], rounds: int, slice_s: float,
                     accounting: Callable[[Turns], AbstractContextManager] | None = None
                     ) -> None:
    """One unmeasured warm-up slice per side, then ``rounds`` rounds of one slice per side,
    the order rotated by one each round. A slice ends by closing the turn and waiting for the
    side's requests in flight (they count, as does the time they take), so the next side
    starts on an idle server. ``accounting(side)`` wraps each measured slice (a bench's own
    figures per slice, such as CPU used). Finally every side's clients are released to stop."""
    for turn in range(-1, rounds):
        shift = max(turn, 0) % len(sides)
        for side in sides[shift:] + sides[:shift]:
            with (accounting(side) if accounting and turn >= 0 else nullcontext()):
                before, started = side.done(), time.perf_counter()
                side.on.set()
                await asyncio.sleep(slice_s)
                side.on.clear()
                await side.idle.wait()
                seconds = time.perf_counter() - started
            if turn >= 0:
                side.rates.append((side.done() - before) / seconds)
    for side in sides:
        side.stopped = True
        side.on.set()
