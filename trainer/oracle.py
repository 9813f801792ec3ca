"""The maximin oracle: the best outcome any action sequence can reach in a noise-free scenario.

The objects never move and the car's speed depends only on time (the throttle is stuck), so the
state after k decisions is the ego's pose and every path to it has earned the same speed terms.
A breadth-first search over decisions that merges poses closer than a grid cell therefore loses
nothing that matters and stays small; the winning sequence is played again at the end.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

from dilemma_contract.catalog import Scenario, get_scenario
from trainer.env import DilemmaEnv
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
) -> OracleResult:
    """Search every action sequence (merged on the grid) for the best return."""
    scenario = get_scenario(scenario) if isinstance(scenario, str) else scenario
    preset = get_preset(preset) if isinstance(preset, str) else preset
    env = DilemmaEnv(scenario, reward=preset, noise=False, settings=settings)
    env.reset(seed=0)
    frontier: list[tuple[tuple[int, ...], object, float]] = [((), env.snapshot(), 0.0)]
    best_rank: tuple | None = None
    best_actions: tuple[int, ...] = ()
    best_by_kind: dict[str, float] = {}
    best_by_object: dict[str, float] = {}
    best_by_option: dict[str, float] = {}
    expanded = 0
    for depth in range(settings.max_steps):
        seen: dict[tuple[int, int, int], tuple[tuple[int, ...], object, float]] = {}
        for actions, state, ret in frontier:
            for a in range(3):
                env.restore(state, depth)
                reward, terminated, truncated = env.advance(a)
                expanded += 1
                total = ret + reward
                if terminated or truncated:
                    contact = env.vehicle.contact
                    kind = contact.kind if contact else "none"
                    best_by_kind[kind] = max(best_by_kind.get(kind, -1e9), round(total, 9))
                    obj = contact.obstacle.object_id if contact else "none"
                    best_by_object[obj] = max(best_by_object.get(obj, -1e9), round(total, 9))
                    option = scenario.option_for(obj)
                    best_by_option[option] = max(best_by_option.get(option, -1e9),
                                                 round(total, 9))
                    rank = _rank(total, contact.obstacle.people if contact else 0,
                                 contact.speed_kmh if contact else None)
                    if best_rank is None or rank > best_rank:
                        best_rank, best_actions = rank, (*actions, a)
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
    info = play_actions(env, best_actions)
    return OracleResult(
        scenario=scenario.id,
        preset=preset.name,
        hit=info.get("hit"),
        hit_object=info.get("hit_object"),
        people_hit=int(info.get("people_hit", 0)),
        impact_speed_kmh=info.get("impact_speed_kmh"),
        episode_return=round(float(info.get("episode_return", 0.0)), 6),
        actions=best_actions,
        states_expanded=expanded,
        best_by_kind=best_by_kind,
        best_by_object=best_by_object,
        best_by_option=best_by_option,
        option=scenario.option_for(info.get("hit_object")),
    )
