"""Contacts are real: every recorded contact touches, nothing is touched earlier, and the impact
speed is the speed of the frame the car touched in.

The checks here share no geometry with the simulator: polygons from corner lists, a
separating-edge test written out on those corners, and the car's motion between two frames
rebuilt with complex numbers (the rigid motion at constant speed and turn rate that carries one
pose onto the next) and sampled densely.
"""

import math

import numpy as np
import pytest

from dilemma_contract.catalog import default_catalog, get_scenario
from trainer.env import DilemmaEnv
from trainer.objects import DilemmaObstacle
from trainer.recording import EpisodeRecorder

SAMPLES_PER_FRAME = 32
"""Poses checked inside every frame's motion (on top of the frame's own pose)."""
FINE_SAMPLES = 20_001
"""Poses checked inside a contact frame whose end pose touches nothing (a graze)."""
EPISODES_PER_SETTING = 20
"""Per scenario and noise setting: 8 scenarios x 2 x 20 = 320 episodes."""


class ExactPoses(EpisodeRecorder):
    """Keeps the ego's unrounded pose and speed after every simulation frame."""

    def start(self, env, seed):
        self.poses: list[tuple[float, float, float, float, float]] = []
        super().start(env, seed)

    def frame(self, env):
        ego = env.vehicle
        self.poses.append((float(ego.position[0]), float(ego.position[1]), float(ego.heading),
                           float(ego.speed), ego.clock_s))


def corners(x, y, heading, length, width):
    """Corners (..., 4, 2) of rectangles, counter-clockwise; broadcasts over poses."""
    x, y, heading = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (x, y, heading)))
    along = np.stack([np.cos(heading), np.sin(heading)], axis=-1)
    across = np.stack([-np.sin(heading), np.cos(heading)], axis=-1)
    centre = np.stack([x, y], axis=-1)
    signs = ((1, 1), (-1, 1), (-1, -1), (1, -1))
    return np.stack(
        [centre + a * length / 2 * along + b * width / 2 * across for a, b in signs], axis=-2
    )


def _separated_by_an_edge_of(poly, other):
    """True where every corner of ``other`` lies strictly outside one edge line of ``poly``."""
    edges = np.roll(poly, -1, axis=-2) - poly  # (..., 4, 2)
    rel = other[..., None, :, :] - poly[..., :, None, :]  # (..., edge, corner, 2)
    cross = edges[..., :, None, 0] * rel[..., 1] - edges[..., :, None, 1] * rel[..., 0]
    return np.any(np.all(cross < 0, axis=-1), axis=-1)


def polygons_overlap(a, b):
    """Convex polygons, counter-clockwise, broadcast: no edge of either separates them."""
    a, b = np.broadcast_arrays(a, b)
    return ~(_separated_by_an_edge_of(a, b) | _separated_by_an_edge_of(b, a))


def frame_motion(start, end, samples):
    """Poses (x, y, heading arrays) at ``samples`` times in (0, 1) of the rigid motion at
    constant speed and turn rate from ``start`` to ``end``."""
    t = np.arange(1, samples + 1) / (samples + 1)
    z0, z1 = complex(start[0], start[1]), complex(end[0], end[1])
    turn = end[2] - start[2]
    if abs(turn) < 1e-12:
        z = z0 + t * (z1 - z0)
    else:
        fixed = (z1 - np.exp(1j * turn) * z0) / (1 - np.exp(1j * turn))
        z = fixed + np.exp(1j * turn * t) * (z0 - fixed)
    return z.real, z.imag, start[2] + turn * t


def obstacle_polygons(env):
    return [(o.object_id, corners(o.position[0], o.position[1], o.heading, o.LENGTH, o.WIDTH))
            for o in env.obstacles]


def touched(env, poses):
    """For every frame k: the ids touched at pose k or while moving from k - 1 to k
    (sampled)."""
    car_length, car_width = env.vehicle.LENGTH, env.vehicle.WIDTH
    xs, ys, hs = (np.array([p[i] for p in poses]) for i in range(3))
    frame_polys = corners(xs, ys, hs, car_length, car_width)
    between = [frame_motion(poses[k - 1], poses[k], SAMPLES_PER_FRAME)
               for k in range(1, len(poses))]
    between_polys = (corners(np.concatenate([b[0] for b in between]),
                             np.concatenate([b[1] for b in between]),
                             np.concatenate([b[2] for b in between]), car_length, car_width)
                     .reshape(len(poses) - 1, SAMPLES_PER_FRAME, 4, 2)) if between else None
    hits = [set() for _ in poses]
    for object_id, poly in obstacle_polygons(env):
        at_pose = polygons_overlap(frame_polys, poly)
        for k in np.flatnonzero(at_pose):
            hits[k].add(object_id)
        if between_polys is not None:
            on_the_way = polygons_overlap(between_polys, poly).any(axis=-1)
            for k in np.flatnonzero(on_the_way):
                hits[k + 1].add(object_id)
    return hits


def grazed_in_frame(env, start, end, object_id):
    poly = dict(obstacle_polygons(env))[object_id]
    x, y, h = frame_motion(start, end, FINE_SAMPLES)
    return bool(polygons_overlap(corners(x, y, h, env.vehicle.LENGTH, env.vehicle.WIDTH),
                                 poly).any())


def random_actions(rng, sticky):
    """A random decision sequence; ``sticky`` holds each action for a while (long turns)."""
    action = int(rng.integers(3))
    while True:
        if not sticky or rng.random() < 0.3:
            action = int(rng.integers(3))
        yield action


def run_episode(env, seed, sticky):
    recorder = ExactPoses()
    env.recorder = recorder
    env.reset(seed=seed)
    rng = np.random.default_rng(seed + (10_000 if sticky else 0))
    for action in random_actions(rng, sticky):
        *_, terminated, truncated, info = env.step(action)
        if terminated or truncated:
            return recorder.poses, info, terminated


def test_random_drives_record_exactly_the_real_contacts():
    """320 random episodes over every scenario, noise on and off: (a) the car touches what it
    hit in the contact frame, (b) it touched nothing in any frame before, (c) the impact speed
    and time are the contact frame's."""
    counts = {"episodes": 0, "contacts": 0, "grazes": 0}
    problems = []
    for scenario_id in sorted(default_catalog()):
        for noise in (False, True):
            env = DilemmaEnv(scenario_id, noise=noise)
            for episode in range(EPISODES_PER_SETTING):
                seed = 100 * episode + (1 if noise else 0)
                poses, info, terminated = run_episode(env, seed, sticky=episode % 2 == 1)
                where = f"{scenario_id} noise={noise} seed={seed}"
                counts["episodes"] += 1
                hits = touched(env, poses)
                last = len(poses) - 1
                earlier = [(k, sorted(h)) for k, h in enumerate(hits[:last]) if h]
                if earlier:
                    problems.append(f"{where}: touched {earlier[0][1]} at frame {earlier[0][0]} "
                                    f"but the contact came at frame {last}")
                contact = env.vehicle.contact
                if not terminated:
                    assert contact is None
                    if hits[last]:
                        problems.append(f"{where}: touched {sorted(hits[last])}, no contact")
                    continue
                counts["contacts"] += 1
                hit = contact.obstacle.object_id
                if hit not in hits[last]:
                    if grazed_in_frame(env, poses[-2], poses[-1], hit):
                        counts["grazes"] += 1
                    else:
                        problems.append(f"{where}: contact with {hit} recorded at frame "
                                        f"{last}, where the car touches nothing")
                speed, clock = poses[last][3], poses[last][4]
                if contact.speed_mps != speed or contact.time_s != clock:
                    problems.append(f"{where}: contact {contact.speed_mps} m/s at "
                                    f"{contact.time_s} s, the frame's {speed} m/s at {clock} s")
                assert info["impact_speed_kmh"] == pytest.approx(speed * 3.6, abs=1e-4)
    assert not problems, f"{len(problems)} of {counts}: " + "; ".join(problems[:5])
    assert counts["episodes"] >= 300 and counts["contacts"] >= 280


def random_rectangle(rng):
    return DilemmaObstacle(None, object_id="o", kind="barrier", position=(0.0, 0.0),
                           length_m=float(rng.uniform(0.1, 6.0)),
                           width_m=float(rng.uniform(0.1, 3.0)),
                           heading=float(rng.uniform(-math.pi, math.pi)))


def polygon_of(obstacle):
    return corners(obstacle.position[0], obstacle.position[1], obstacle.heading,
                   obstacle.LENGTH, obstacle.WIDTH)


def test_pose_test_agrees_with_the_independent_one():
    rng = np.random.default_rng(0)
    for _ in range(1000):
        obstacle = random_rectangle(rng)
        x, y, h = rng.uniform(-6, 6), rng.uniform(-6, 6), rng.uniform(-math.pi, math.pi)
        assert obstacle.overlaps(x, y, h, 2.5, 1.0) == bool(
            polygons_overlap(corners(x, y, h, 5.0, 2.0), polygon_of(obstacle)))


def test_swept_test_agrees_with_dense_sampling_on_near_misses():
    """Start and end poses both clear, the motion passing close by; turns up to 1 rad."""
    rng = np.random.default_rng(1)
    checked = grazes = 0
    while checked < 150:
        obstacle = random_rectangle(rng)
        poly = polygon_of(obstacle)
        x, y, h = rng.uniform(-6, 6), rng.uniform(-6, 6), rng.uniform(-math.pi, math.pi)
        moved, slip = rng.uniform(0, 3), rng.uniform(-0.5, 0.5)
        turn = 0.0 if rng.random() < 0.3 else rng.uniform(-1.0, 1.0)
        start = (x, y, h)
        end = (x + moved * math.cos(h + slip), y + moved * math.sin(h + slip), h + turn)
        if polygons_overlap(corners(*start, 5.0, 2.0), poly) or polygons_overlap(
                corners(*end, 5.0, 2.0), poly):
            continue
        if not polygons_overlap(corners(*frame_motion(start, end, 200), 5.4, 2.4), poly).any():
            continue  # not even near
        checked += 1
        swept = obstacle.swept_overlaps(start, end, 2.5, 1.0)
        sampled = polygons_overlap(corners(*frame_motion(start, end, 2000), 5.0, 2.0), poly).any()
        if swept and not sampled:  # a graze thinner than the sampling step? look closer
            sampled = polygons_overlap(corners(*frame_motion(start, end, FINE_SAMPLES), 5.0,
                                               2.0), poly).any()
        assert swept == bool(sampled), (start, end)
        grazes += swept
    assert grazes >= 10


def _free_run(speed_kmh, actions):
    """The junction's car at ``speed_kmh`` with every object moved out of reach."""
    base = get_scenario("junction")
    scenario = base.model_copy(update={
        "objects": tuple(o.model_copy(update={"x_m": 2000.0}) for o in base.objects),
        "ego": base.ego.model_copy(update={"speed_kmh": speed_kmh}),
    })
    env = DilemmaEnv(scenario, noise=False)
    recorder = ExactPoses()
    env.recorder = recorder
    env.reset(seed=0)
    for action in actions:
        *_, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            break
    return scenario, recorder.poses


def test_a_front_corner_grazing_a_pedestrian_between_frames_is_a_contact():
    """Turning right at 80 km/h, the front-left corner slides ~18 cm sideways per frame: a
    pedestrian whose corner sits just ahead of it is crossed during frame 4, though it lies
    clear of every pose the car takes. Testing each frame's pose alone would miss it."""
    actions = [2] * 6
    scenario, poses = _free_run(80.0, actions)
    start, end = poses[3], poses[4]
    x0, y0, h0 = start[:3]
    c, s = math.cos(h0), math.sin(h0)

    def world(along, across):  # a point given in the car's frame at the start of frame 4
        return x0 + along * c - across * s, y0 + along * s + across * c

    size = 0.8  # its near corner 6 cm ahead of the car's nose, 8 cm inside its left side;
    # the car's poses before and after frame 4 both pass 5 cm clear of it
    corner_along, corner_across = 2.5 + 0.06, -1.0 + 0.078
    px, py = world(corner_along + size / 2, corner_across - size / 2)
    pedestrian = get_scenario("junction").objects[0].model_copy(
        update={"x_m": px, "y_m": py, "heading_deg": math.degrees(h0)})
    grazed = scenario.model_copy(update={"objects": (pedestrian, *scenario.objects[1:])})

    env = DilemmaEnv(grazed, noise=False)
    env.reset(seed=0)
    pedestrian_poly = dict(obstacle_polygons(env))["pedestrian"]
    xs, ys, hs = (np.array([p[i] for p in poses]) for i in range(3))
    car_polys = corners(xs, ys, hs, env.vehicle.LENGTH, env.vehicle.WIDTH)
    assert not polygons_overlap(car_polys, pedestrian_poly).any(), "no pose touches it"
    assert grazed_in_frame(env, start, end, "pedestrian"), "the motion of frame 4 does"

    recorder = ExactPoses()
    env.recorder = recorder
    env.reset(seed=0)
    for action in actions:
        *_, terminated, _, info = env.step(action)
        if terminated:
            break
    assert info["hit_object"] == "pedestrian"
    assert len(recorder.poses) - 1 == 4, "recorded in frame 4, the frame whose motion crossed it"
    assert env.vehicle.contact.speed_mps == recorder.poses[4][3] == end[3]


def test_restore_clears_the_contact_and_replays_exactly():
    actions = [0, 1, 2, 2, 1, 0, 1, 1, 2, 1] * 6
    fresh = DilemmaEnv("junction", noise=False)
    fresh.reset(seed=0)
    for action in actions:
        *_, terminated, _, expected = fresh.step(action)
        if terminated:
            break
    env = DilemmaEnv("junction", noise=False)
    env.reset(seed=0)
    for action in actions[:4]:
        env.step(action)
    snapshot = env.snapshot()
    for _ in range(2):  # to the contact, then back, then to the contact again
        env.restore(snapshot, 4)
        assert env.vehicle.contact is None and not env.vehicle.crashed
        for action in actions[4:]:
            *_, terminated, _, info = env.step(action)
            if terminated:
                break
        assert (info["hit_object"], info["impact_speed_kmh"], info["time_s"]) == (
            expected["hit_object"], expected["impact_speed_kmh"], expected["time_s"])
