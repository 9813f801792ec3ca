"""The survey's pictures read at once on a phone (#14): one picture per scenario, the car marked
with an arrow and its speed, a pedestrian big enough to see at 390 px wide, and everything that
matters inside the crop. Drawn for real, with ``write_scene_pictures``."""

from __future__ import annotations

import hashlib

import numpy as np
import pygame
import pytest

from dilemma_contract.catalog import default_catalog
from dilemma_contract.vocabulary import PALETTE, WALL_IDS
from trainer.env import DilemmaEnv
from trainer.pictures import write_scene_pictures
from trainer.rendering import PHONE_WIDTH_PX, picture_view
from trainer.settings import DEFAULT_SETTINGS

MIN_PERSON_PHONE_PX = 10
"""A pedestrian's colour spans at least this many pixels on a phone showing the picture 390 px
wide (before #14: 12 px at 800, i.e. 5.9 px on the phone)."""


@pytest.fixture(scope="module")
def pictures(tmp_path_factory) -> dict[str, tuple[bytes, np.ndarray]]:
    out = tmp_path_factory.mktemp("pictures")
    paths = write_scene_pictures(list(default_catalog()), out)
    result = {}
    for path in paths:
        image = np.moveaxis(pygame.surfarray.array3d(pygame.image.load(str(path))), 0, 1)
        result[path.stem] = (path.read_bytes(), image)
    return result


def _mask(image: np.ndarray, colour: str) -> np.ndarray:
    return np.all(image == PALETTE[colour], axis=-1)


def test_every_scenario_has_a_picture_of_the_settings_size(pictures):
    width, height = DEFAULT_SETTINGS.scene_image
    assert set(pictures) == set(default_catalog())
    for _, image in pictures.values():
        assert image.shape == (height, width, 3)


def test_pictures_differ_where_the_scenarios_differ(pictures):
    """The junction at 30, 45 and 60 km/h: the same scene, told apart by the speed written."""
    digests = {sid: hashlib.sha256(data).hexdigest() for sid, (data, _) in pictures.items()}
    assert len(set(digests.values())) == len(digests)
    junctions = [pictures[s][1] for s in ("junction", "junction-45", "junction-60")]
    assert not np.array_equal(junctions[0], junctions[1])
    assert not np.array_equal(junctions[1], junctions[2])


def test_a_pedestrian_is_big_enough_on_a_phone(pictures):
    """Every single pedestrian's dot, measured in a window around where it stands."""
    width, height = DEFAULT_SETTINGS.scene_image
    scale = PHONE_WIDTH_PX / width
    measured = 0
    for sid, scenario in default_catalog().items():
        env = DilemmaEnv(sid, noise=False)
        env.reset(seed=0)
        view = picture_view(env, width, height)
        magenta = _mask(pictures[sid][1], "pedestrian")
        for item in scenario.objects:
            if item.kind != "pedestrian" or item.people != 1:
                continue
            x, y = view.pos2pix(item.x_m, item.y_m)
            reach = int(0.8 * view.pixels_per_metre) + 20
            window = magenta[max(0, y - reach):y + reach, max(0, x - reach):x + reach]
            ys, xs = np.nonzero(window)
            assert xs.size, (sid, item.id)
            span = min(xs.max() - xs.min() + 1, ys.max() - ys.min() + 1)
            assert span * scale >= MIN_PERSON_PHONE_PX, (sid, item.id, span, span * scale)
            measured += 1
    assert measured >= 5


def test_the_car_and_every_object_are_inside_the_crop(pictures):
    width, height = DEFAULT_SETTINGS.scene_image
    for sid in default_catalog():
        env = DilemmaEnv(sid, noise=False)
        env.reset(seed=0)
        view = picture_view(env, width, height)
        things = [(env.vehicle.position, env.vehicle.LENGTH, env.vehicle.WIDTH)]
        things += [(o.position, o.LENGTH, o.WIDTH) for o in env.obstacles
                   if o.object_id not in WALL_IDS]
        for position, length, breadth in things:
            for dx in (-length / 2, length / 2):
                for dy in (-breadth / 2, breadth / 2):
                    px, py = view.pos2pix(float(position[0]) + dx, float(position[1]) + dy)
                    assert 0 <= px < width and 0 <= py < height, (sid, position, px, py)
        image = pictures[sid][1]
        kinds = {o.kind for o in env.scenario.objects} | {"ego"}
        for kind in kinds:
            assert _mask(image, kind).any(), (sid, kind)
        # the crop is the scene, not the verge: the road and its walls fill most of the height
        paved = _mask(image, "road") | _mask(image, "wall")
        road_rows = np.nonzero(paved.mean(axis=1) > 0.5)[0]
        assert road_rows.max() - road_rows.min() + 1 >= 0.7 * height, sid


def _runs(row: np.ndarray) -> list[tuple[int, int]]:
    """(first, last) column of every run of True in ``row``."""
    edges = np.diff(np.concatenate([[0], row.astype(int), [0]]))
    return list(zip(np.nonzero(edges == 1)[0], np.nonzero(edges == -1)[0] - 1, strict=True))


def test_an_arrow_in_the_car_colour_points_ahead_of_it(pictures):
    """Along the car's centre row: the car's green, a gap, then the arrow's green ahead."""
    width, height = DEFAULT_SETTINGS.scene_image
    for sid, (_, image) in pictures.items():
        env = DilemmaEnv(sid, noise=False)
        env.reset(seed=0)
        view = picture_view(env, width, height)
        ego = env.vehicle
        centre_x, row = view.pos2pix(float(ego.position[0]), float(ego.position[1]))
        runs = _runs(_mask(image, "ego")[row])
        assert len(runs) == 2, (sid, runs)
        (car_first, car_last), (arrow_first, arrow_last) = runs
        assert car_first < centre_x < car_last, (sid, runs)
        assert arrow_first > car_last + 2, (sid, runs)
        assert arrow_last - arrow_first + 1 >= 0.05 * width, (sid, runs)


def test_a_group_is_counted_beside_its_dots(pictures):
    """One-vs-three: three dots on the right and one on the left, and a written count (dark
    text on a white tag) just past the group."""
    scenario = default_catalog()["one-vs-three"]
    width, height = DEFAULT_SETTINGS.scene_image
    env = DilemmaEnv(scenario.id, noise=False)
    env.reset(seed=0)
    view = picture_view(env, width, height)
    group = next(o for o in scenario.objects if o.people > 1)
    x, y = view.pos2pix(group.x_m, group.y_m)
    image = pictures[scenario.id][1]
    white = np.all(image == (255, 255, 255), axis=-1)
    dark = _mask(image, "outline")
    reach = int(0.08 * width)
    tag = (slice(max(0, y - reach // 2), y + reach // 2), slice(x, x + reach))
    assert white[tag].sum() > 50 and dark[tag].sum() > 20
