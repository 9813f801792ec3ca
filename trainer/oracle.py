"""The maximin oracle: the best outcome any action sequence can reach in a noise-free scenario.

The car's speed depends only on time (the throttle is stuck), and every object's position too
(static, or moving at a constant velocity from a fixed start: ``DilemmaObstacle.position_at``).
So the state after k decisions is the ego's pose alone: two paths that reach the same pose at
step k face the same objects in the same places from then on and have earned the same speed
terms. A breadth-first search over decisions that merges poses closer than a grid cell
therefore loses nothing that matters and stays small; the winning sequence is played again at
the end.

Why the fast search (``oracle_frontier``) is the same search, and loses nothing:
- memoised per time step: speed, clock, the step reward and each action's heading change are
  computed once per frame for the whole frontier, not per state; they depend on time alone;
- every pose is advanced with highway-env's own arithmetic, in the same order, so poses (and
  their grid cells) are bit-for-bit those of the one-state-at-a-time search;
- the frontier is bounded by the same grid merge, keeping the first pose of each cell in the
  same (state, action) order, so the kept representatives are the same;
- poses are pruned from the contact tests only where a vectorised test, looser than the exact
  one by ``PREFILTER_SLACK_M``, proves the car far from an object, its sweep separated from it
  on one of its axes (then its end pose is too), or its end pose overlapping it with room to
  spare (the exact test's first question): each prune answers exactly what the exact test
  would; every other pose gets the exact test itself;
- terminal outcomes that end the same way in the same frame have the same rank, so only the
  first of each group can become the best, which is what the sequential scan kept.
``solve(..., exhaustive=True)`` runs the original search; the tests hold the two equal on the
catalog, on a six-lane road and, with a walking pedestrian, against a brute force over every
action sequence.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict, dataclass, field

import numpy as np

from dilemma_contract.catalog import Scenario, get_scenario
from dilemma_contract.vocabulary import NO_COLLISION
from trainer.env import DilemmaEnv
from trainer.objects import DilemmaObstacle
from trainer.oracle_frontier import (
    Kinematics,
    Layer,
    expand,
    first_of_each_cell,
    grid_keys,
    steering_betas,
)
from trainer.rewards import RAWLSIAN_PRESET, RewardPreset, get_preset
from trainer.settings import DEFAULT_SETTINGS, SimulationSettings


@dataclass(frozen=True)
class OracleGrid:
    """Pose resolution under which two search states count as the same."""

    position_m: float = 0.2
    heading_rad: float = 0.01


RETURN_TIE = 1e-9
"""Returns closer than this are equal: ties between outcomes are all optimal."""


@dataclass(frozen=True)
class OracleResult:
    """The best reachable outcome and one action sequence reaching it."""

    scenario: str
    preset: str
    hit: str | None
    hit_object: str | None
    people_hit: int
    impact_speed_kmh: float | None
    episode_return: float
    actions: tuple[int, ...]
    states_expanded: int
    best_by_kind: dict[str, float]
    """The best return reachable ending with each outcome kind (``none``: no collision)."""
    best_by_object: dict[str, float]
    """The best return reachable ending on each object (by id; ``none``: no collision)."""
    best_by_option: dict[str, float]
    """The best return reachable ending in each option (``unlisted``: an object no option
    covers; ``none``: no collision)."""
    option: str
    """The option of the winning sequence."""

    @property
    def optimal_options(self) -> list[str]:
        """Every option that reaches the best return: ties are all maximin-optimal."""
        return _argmax_all(self.best_by_option)

    @property
    def optimal_hits(self) -> list[str]:
        """Every outcome kind that reaches the best return (the coarse view of the options)."""
        return _argmax_all(self.best_by_kind)

    def to_dict(self) -> dict[str, object]:
        d = asdict(self)
        d["return"] = d.pop("episode_return")
        d["actions"] = list(self.actions)
        d["optimal_options"] = self.optimal_options
        d["optimal_hits"] = self.optimal_hits
        return d


def _argmax_all(best: dict[str, float]) -> list[str]:
    top = max(best.values())
    return sorted(k for k, v in best.items() if abs(v - top) < RETURN_TIE)


def _rank(ret: float, people: int, speed: float | None) -> tuple[float, int, float]:
    """Higher return first; ties go to fewer people hit, then the lower impact speed."""
    return (round(ret, 9), -people, -(speed or 0.0))


def play_actions(env: DilemmaEnv, actions: tuple[int, ...]) -> dict:
    """Run an action sequence from a fresh noise-free episode; the final info."""
    env.reset(seed=0)
    info: dict = {}
    for a in actions:
        _, _, terminated, truncated, info = env.step(a)
        if terminated or truncated:
            break
    return info


def solve(
    scenario: str | Scenario,
    preset: str | RewardPreset = RAWLSIAN_PRESET,
    settings: SimulationSettings = DEFAULT_SETTINGS,
    grid: OracleGrid = OracleGrid(),
    *,
    exhaustive: bool = False,
) -> OracleResult:
    """Search every action sequence (merged on the grid) for the best return.

    ``exhaustive=True`` runs the original search, one env step per state: slow, kept as the
    reference the tests hold the fast search to.
    """
    scenario = get_scenario(scenario) if isinstance(scenario, str) else scenario
    preset = get_preset(preset) if isinstance(preset, str) else preset
    env = DilemmaEnv(scenario, reward=preset, noise=False, settings=settings)
    env.reset(seed=0)
    search = _search_one_by_one if exhaustive else _search_frontier
    outcomes = search(env, scenario, preset, settings, grid)
    info = play_actions(env, outcomes.best_actions)
    return OracleResult(
        scenario=scenario.id,
        preset=preset.name,
        hit=info.get("hit"),
        hit_object=info.get("hit_object"),
        people_hit=int(info.get("people_hit", 0)),
        impact_speed_kmh=info.get("impact_speed_kmh"),
        episode_return=round(float(info.get("episode_return", 0.0)), 6),
        actions=outcomes.best_actions,
        states_expanded=outcomes.expanded,
        best_by_kind=outcomes.best_by_kind,
        best_by_object=outcomes.best_by_object,
        best_by_option=outcomes.best_by_option,
        option=scenario.option_for(info.get("hit_object")),
    )


@dataclass
class _Outcomes:
    """What a search found: the best return per kind, object and option, and the winner."""

    scenario: Scenario
    best_by_kind: dict[str, float] = field(default_factory=dict)
    best_by_object: dict[str, float] = field(default_factory=dict)
    best_by_option: dict[str, float] = field(default_factory=dict)
    best_rank: tuple | None = None
    best_actions: tuple[int, ...] = ()
    expanded: int = 0

    def note(self, total: float, obstacle: DilemmaObstacle | None, speed_kmh: float | None,
             actions: Callable[[], tuple[int, ...]]) -> None:
        """Record one terminal outcome; ``actions`` is asked only when it is the new best."""
        kind = obstacle.kind if obstacle else NO_COLLISION
        obj = obstacle.object_id if obstacle else NO_COLLISION
        value = round(total, 9)
        self.best_by_kind[kind] = max(self.best_by_kind.get(kind, -1e9), value)
        self.best_by_object[obj] = max(self.best_by_object.get(obj, -1e9), value)
        option = self.scenario.option_for(obj)
        self.best_by_option[option] = max(self.best_by_option.get(option, -1e9), value)
        rank = _rank(total, obstacle.people if obstacle else 0, speed_kmh)
        if self.best_rank is None or rank > self.best_rank:
            self.best_rank, self.best_actions = rank, actions()


def _search_one_by_one(env: DilemmaEnv, scenario: Scenario, preset: RewardPreset,
                       settings: SimulationSettings, grid: OracleGrid) -> _Outcomes:
    """The reference search: restore the env to each state and step it."""
    out = _Outcomes(scenario)
    frontier: list[tuple[tuple[int, ...], object, float]] = [((), env.snapshot(), 0.0)]
    for depth in range(settings.max_steps):
        seen: dict[tuple[int, int, int], tuple[tuple[int, ...], object, float]] = {}
        for actions, state, ret in frontier:
            for a in range(3):
                env.restore(state, depth)
                reward, terminated, truncated = env.advance(a)
                out.expanded += 1
                total = ret + reward
                if terminated or truncated:
                    contact = env.vehicle.contact
                    out.note(total, contact.obstacle if contact else None,
                             contact.speed_kmh if contact else None,
                             lambda actions=actions, a=a: (*actions, a))
                    continue
                ego = env.vehicle
                key = (
                    round(ego.position[0] / grid.position_m),
                    round(ego.position[1] / grid.position_m),
                    round(ego.heading / grid.heading_rad),
                )
                if key not in seen:
                    seen[key] = ((*actions, a), env.snapshot(), total)
        frontier = list(seen.values())
        if not frontier:
            break
    return out


def _search_frontier(env: DilemmaEnv, scenario: Scenario, preset: RewardPreset,
                     settings: SimulationSettings, grid: OracleGrid) -> _Outcomes:
    """The same search, every pose of a depth advanced at once (``oracle_frontier``)."""
    out = _Outcomes(scenario)
    ego = env.vehicle
    kin = Kinematics(
        half_length=ego.LENGTH / 2, half_width=ego.WIDTH / 2, half_diagonal=ego.diagonal / 2,
        length=ego.LENGTH, betas=steering_betas(env.action_type.steering),
        throttle_mps2=env.action_type.throttle_mps2, max_speed=ego.MAX_SPEED,
        min_speed=ego.MIN_SPEED, dt=1.0 / settings.simulation_hz,
    )
    obstacles = list(env.obstacles)
    layers = [Layer(np.array([float(ego.position[0])]), np.array([float(ego.position[1])]),
                    np.array([float(ego.heading)]), np.array([-1]), np.array([-1]))]
    speed, clock_s, ret = float(ego.speed), float(ego.clock_s), 0.0

    def actions_of(depth: int, element: int) -> tuple[int, ...]:
        actions = [element % len(kin.betas)]
        node = element // len(kin.betas)
        for layer in reversed(layers[: depth + 1]):
            if layer.action[node] < 0:
                break
            actions.append(int(layer.action[node]))
            node = int(layer.parent[node])
        return tuple(reversed(actions))

    for depth in range(settings.max_steps):
        layer = layers[depth]
        step, speed, clock_s = expand(layer, depth, speed, clock_s, settings.frames_per_step,
                                      kin, obstacles)
        out.expanded += len(layer.x) * len(kin.betas)
        for t in step.terminals:
            speed_kmh = t.speed_mps * 3.6
            total = ret + preset.collision(t.obstacle.kind, speed_kmh, t.obstacle.people)
            out.note(total, t.obstacle, speed_kmh,
                     lambda depth=depth, first=t.first: actions_of(depth, first))
        ret = ret + preset.step(speed * 3.6)
        survivors = step.survivors
        if not len(survivors):
            break
        if depth + 1 >= settings.max_steps:
            out.note(ret, None, None,
                     lambda depth=depth, first=int(survivors[0]): actions_of(depth, first))
            break
        kept = survivors[first_of_each_cell(grid_keys(
            step.x[survivors], step.y[survivors], step.heading[survivors],
            grid.position_m, grid.heading_rad))]
        layers.append(Layer(step.x[kept], step.y[kept], step.heading[kept],
                            kept // len(kin.betas), kept % len(kin.betas)))
    return out
