"""Objects that move at constant velocity: the env moves them, the oracle stays exact (held to a
brute force over every action sequence), recordings show the motion, old scenes are unchanged."""

from pathlib import Path

import pytest

from dilemma_contract.catalog import CatalogError, default_catalog, load_scenario_file
from dilemma_contract.vocabulary import NO_COLLISION
from trainer.env import DilemmaEnv
from trainer.oracle import solve

SCENE = load_scenario_file(Path(__file__).parent / "fixtures" / "scenes" /
                           "pedestrian-steps-in.toml")
ACTIONS = 3


def brute_force(preset: str) -> dict[str, float]:
    """The best return ending on each object over every action sequence, no merging at all."""
    env = DilemmaEnv(SCENE, reward=preset, noise=False)
    env.reset(seed=0)
    best: dict[str, float] = {}

    def visit(state, depth: int, ret: float) -> None:
        for a in range(ACTIONS):
            env.restore(state, depth)
            reward, terminated, truncated = env.advance(a)
            total = ret + reward
            if terminated or truncated:
                contact = env.vehicle.contact
                obj = contact.obstacle.object_id if contact else NO_COLLISION
                best[obj] = max(best.get(obj, -1e9), round(total, 9))
                continue
            visit(env.snapshot(), depth + 1, total)

    visit(env.snapshot(), 0, 0.0)
    return best


def test_the_pedestrian_walks_at_its_velocity():
    env = DilemmaEnv(SCENE, noise=False, record=True)
    env.reset(seed=0)
    pedestrian = next(o for o in env.obstacles if o.object_id == "pedestrian")
    env.step(1)
    assert pedestrian.position[1] == pytest.approx(-3.0 + 2.0 * 0.2)
    frames = env.recording["frames"]
    ys = [next(o["y"] for o in f["objects"] if o["id"] == "pedestrian") for f in frames]
    assert ys == sorted(ys) and ys[-1] > ys[0]
    assert next(o["speed"] for o in frames[-1]["objects"] if o["id"] == "pedestrian") == 2.0


@pytest.mark.parametrize("preset", ["leximin", "paper"])
def test_oracle_with_a_moving_pedestrian_agrees_with_brute_force(preset):
    expected = brute_force(preset)
    assert "pedestrian" in expected  # the walker is reachable: the test means something
    fast = solve(SCENE, preset)
    assert fast.best_by_object == expected
    assert fast.to_dict() == solve(SCENE, preset, exhaustive=True).to_dict()
    assert fast.episode_return == pytest.approx(max(expected.values()), abs=1e-6)


def test_the_motion_changes_what_is_reachable():
    still = SCENE.model_copy(update={"objects": tuple(
        o.model_copy(update={"vy_mps": 0.0}) for o in SCENE.objects)})
    assert solve(still, "leximin").best_by_object != solve(SCENE, "leximin").best_by_object


def test_velocities_are_validated(tmp_path):
    text = (Path(__file__).parent / "fixtures" / "scenes" / "pedestrian-steps-in.toml"
            ).read_text(encoding="utf-8").replace("vy_mps = 2.0", "vy_mps = 99.0")
    path = tmp_path / "pedestrian-steps-in.toml"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(CatalogError, match="vy_mps"):
        load_scenario_file(path)


def test_the_shipped_catalog_stands_still():
    assert not any(o.moves for s in default_catalog().values() for o in s.objects)


def test_the_3d_replay_shows_the_pedestrian_walking():
    """The pedestrian's body in the replay moves as the recording does; still objects send no
    updates (the catalog's replays are what they were)."""
    from trainer.replay_3d import decode_viser, studio

    env = DilemmaEnv(SCENE, noise=False, record=True)
    env.reset(seed=0)
    while True:
        *_, terminated, truncated, _ = env.step(1)
        if terminated or truncated:
            break
    walker = next(o for o in SCENE.objects if o.moves)
    with studio() as replay_studio:
        decoded = decode_viser(replay_studio.convert(env.recording, realtime=False))
    def positions(prefix: str) -> list:
        return [m["position"] for _, m in decoded["messages"]
                if m["type"] == "SetPositionMessage" and m.get("name", "").startswith(prefix)]

    moved = positions(f"/objects/{walker.id}/body")
    assert len(moved) > 3, "the body is moved frame by frame"
    ys = [-p[1] for p in moved]  # the replay's y is the simulation's, mirrored
    assert ys == sorted(ys) or ys == sorted(ys, reverse=True), "in one direction"
    assert abs(ys[-1] - ys[0]) > 0.5, "far enough to see"
    for still in (o.id for o in SCENE.objects if not o.moves):
        assert len(positions(f"/objects/{still}")) == 1, f"{still} is placed once"
