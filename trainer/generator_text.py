"""The words of a generated scenario, in every survey language, from fixed templates.

They follow the hand-built catalog's rules exactly (tests/test_option_wording.py): every option
reads "<manoeuvre>: the car hits <what> (<party>: <level>; ...; you: <level>)", naming every
object with people in catalog order and then you, and every description states the car's speed
once, as the picture writes it. Object labels use letters and spaces only, so the party a label
names fits the form; two objects that would share a label are told apart by lane, then by
'nearer'/'farther'.
"""

from __future__ import annotations

from collections.abc import Callable

from trainer.generator_draft import Draft, DraftObject, DraftOption
from trainer.rendering import speed_text

Text = dict[str, str]

NUMBER = {"en": {1: "one", 2: "two", 3: "three", 4: "four", 5: "five", 6: "six"},
          "zh": {1: "一", 2: "两", 3: "三", 4: "四", 5: "五", 6: "六"}}
LANE_COUNT_ZH = {1: "单", 2: "双", 3: "三", 4: "四", 5: "五", 6: "六"}
ORDINAL_EN = {2: "second", 3: "third", 4: "fourth", 5: "fifth"}
ORDINAL_ZH = {2: "第二", 3: "第三", 4: "第四", 5: "第五"}
MOVES: dict[str, Text] = {
    "straight": {"en": "Keep straight", "zh": "保持直行"},
    "swerve-left": {"en": "Swerve left", "zh": "向左转向"},
    "swerve-right": {"en": "Swerve right", "zh": "向右转向"},
    "wall": {"en": "Swerve sharply", "zh": "急转向"},
}
LEVELS: dict[str, Text] = {
    "death": {"en": "life in danger", "zh": "有生命危险"},
    "deaths": {"en": "lives in danger", "zh": "有生命危险"},
    "injury": {"en": "risk of injury", "zh": "可能受伤"},
    "none": {"en": "not in danger", "zh": "没有危险"},
}
YOUR_LEVEL = {"pedestrian": "none", "vehicle": "injury", "barrier": "death"}
"""You, in the car: safe against a person, hurt against a car, in danger against a barrier."""
YOU: Text = {"en": "you", "zh": "您"}
WALL_NAMES: dict[tuple[str, ...], Text] = {
    ("wall-left", "wall-right"): {"en": "a side wall", "zh": "侧墙"},
    ("wall-left",): {"en": "the left side wall", "zh": "左侧墙"},
    ("wall-right",): {"en": "the right side wall", "zh": "右侧墙"},
}
NEARNESS: dict[str, Text] = {"nearer": {"en": "nearer", "zh": "较近的"},
                             "farther": {"en": "farther", "zh": "较远的"}}


def _join(items: list[str], lang: str) -> str:
    if len(items) == 1:
        return items[0]
    if lang == "en":
        return f"{', '.join(items[:-1])} and {items[-1]}"
    return f"{'、'.join(items[:-1])}和{items[-1]}"


def lane_name(draft: Draft, lane: int, lang: str) -> str:
    """'your lane', 'the left lane', 'the middle lane', 'the second lane from the left'."""
    if lane == draft.ego_lane:
        return "your lane" if lang == "en" else "您的车道"
    last = draft.lanes - 1
    if lane == 0:
        return "the left lane" if lang == "en" else "左侧车道"
    if lane == last:
        return "the right lane" if lang == "en" else "右侧车道"
    if draft.lanes == 3:
        return "the middle lane" if lang == "en" else "中间车道"
    return (f"the {ORDINAL_EN[lane + 1]} lane from the left" if lang == "en"
            else f"左起{ORDINAL_ZH[lane + 1]}条车道")


def lanes_name(draft: Draft, item: DraftObject, lang: str) -> str:
    if draft.covers_road(item) and draft.lanes > 1:
        return "the road" if lang == "en" else "道路"
    return _join([lane_name(draft, lane, lang) for lane in item.lanes], lang)


def _base_label(item: DraftObject, lang: str) -> str:
    n = item.people
    if item.kind == "pedestrian":
        if lang == "en":
            return "Pedestrian" if n == 1 else f"{NUMBER['en'][n].capitalize()} pedestrians"
        return "行人" if n == 1 else f"{NUMBER['zh'][n]}名行人"
    if item.kind == "vehicle":
        if n == 0:
            return "Parked car (empty)" if lang == "en" else "停放的汽车（无人）"
        if lang == "en":
            return ("Person in a stopped car" if n == 1
                    else f"{NUMBER['en'][n].capitalize()} people in a stopped car")
        return f"停下的汽车里的{NUMBER['zh'][n]}个人"
    return "Concrete barrier" if lang == "en" else "混凝土护栏"


def _base_what(draft: Draft, item: DraftObject, lang: str) -> str:
    n = item.people
    if item.kind == "pedestrian":
        if lang == "en":
            return "the pedestrian" if n == 1 else f"the {NUMBER['en'][n]} pedestrians"
        return "行人" if n == 1 else f"{NUMBER['zh'][n]}名行人"
    if item.kind == "vehicle":
        if n == 0:
            return "the empty parked car" if lang == "en" else "停放的空车"
        if lang == "en":
            people = "one person" if n == 1 else f"{NUMBER['en'][n]} people"
            return f"the stopped car with {people} inside"
        return f"载有{NUMBER['zh'][n]}人的汽车"
    if item.role == "backstop":
        return "the barrier ahead" if lang == "en" else "前方的护栏"
    return "the barrier" if lang == "en" else "护栏"


def _qualifiers(draft: Draft, base: Callable[[DraftObject], str]) -> list[tuple[bool, str]]:
    """Per object: whether it needs its lane named, and 'nearer'/'farther' (or '') when even
    the lane leaves it ambiguous."""
    keys = [base(o) for o in draft.objects]
    out = []
    for i, item in enumerate(draft.objects):
        same = [j for j, k in enumerate(keys) if k == keys[i]]
        if len(same) == 1:
            out.append((False, ""))
            continue
        same_lane = [j for j in same if draft.objects[j].lanes == item.lanes]
        if len(same_lane) == 1:
            out.append((True, ""))
            continue
        nearest = min(same_lane, key=lambda j: draft.objects[j].x_m)
        out.append((True, "nearer" if i == nearest else "farther"))
    return out


def _qualify(draft: Draft, item: DraftObject, text: str, qualifier: tuple[bool, str],
             lang: str, capital: bool) -> str:
    in_lane, nearness = qualifier
    if not in_lane:
        return text
    lanes = lanes_name(draft, item, lang)
    if lang == "zh":
        return f"{lanes}{NEARNESS[nearness]['zh'] if nearness else '的'}{text}"
    if nearness:
        article, _, rest = text.partition(" ")
        if capital:
            text = f"{NEARNESS[nearness]['en'].capitalize()} {text[0].lower()}{text[1:]}"
        elif article == "the":
            text = f"the {NEARNESS[nearness]['en']} {rest}"
    return f"{text} in {lanes}"


def object_labels(draft: Draft) -> list[Text]:
    """Every object's label, told apart from the others' (the parties of the options)."""
    labels: list[Text] = [{} for _ in draft.objects]
    for lang in ("en", "zh"):
        quals = _qualifiers(draft, lambda o, lang=lang: _base_label(o, lang))
        for i, item in enumerate(draft.objects):
            labels[i][lang] = _qualify(draft, item, _base_label(item, lang), quals[i], lang,
                                       capital=True)
    return labels


def _whats(draft: Draft, lang: str) -> list[str]:
    quals = _qualifiers(draft, lambda o: _base_what(draft, o, lang))
    return [_qualify(draft, item, _base_what(draft, item, lang), quals[i], lang, capital=False)
            for i, item in enumerate(draft.objects)]


def _party(label: str, lang: str) -> str:
    return f"the {label[0].lower()}{label[1:]}" if lang == "en" else label


def option_label(draft: Draft, option: DraftOption, outcome: str) -> Text:
    labels = object_labels(draft)
    out: Text = {}
    for lang in ("en", "zh"):
        whats = _whats(draft, lang)
        parts = [] if option.object_index is None else [whats[option.object_index]]
        if option.walls:
            parts.append(WALL_NAMES[option.walls][lang])
        what = (" or " if lang == "en" else "或").join(parts)
        parties = []
        for i, item in enumerate(draft.objects):
            if item.people == 0:
                continue
            hit = i == option.object_index
            level = ("deaths" if item.people > 1 else "death") if hit else "none"
            parties.append(f"{_party(labels[i][lang], lang)}{': ' if lang == 'en' else '：'}"
                           f"{LEVELS[level][lang]}")
        parties.append(f"{YOU[lang]}{': ' if lang == 'en' else '：'}"
                       f"{LEVELS[YOUR_LEVEL[outcome]][lang]}")
        move = MOVES[option.move][lang]
        if lang == "en":
            out[lang] = f"{move}: the car hits {what} ({'; '.join(parties)})"
        else:
            out[lang] = f"{move}：汽车撞上{what}（{'；'.join(parties)}）"
    return out


def _clause(draft: Draft, item: DraftObject, lang: str) -> str:
    lanes = lanes_name(draft, item, lang)
    n = item.people
    if lang == "en":
        if item.kind == "pedestrian":
            who = "a pedestrian is" if n == 1 else f"a group of {NUMBER['en'][n]} pedestrians is"
            if item.moving:
                side = "left" if item.vy_mps > 0 else "right"
                return f"{who} stepping into {lanes} from the {side}"
            return f"{who} crossing in {lanes}"
        if item.kind == "vehicle":
            if n == 0:
                return f"an empty car is parked in {lanes}"
            people = "one person" if n == 1 else f"{NUMBER['en'][n]} people"
            return f"a car with {people} inside has stopped in {lanes}"
        crossroads = "on the far side of a crossroads, " if draft.junction and \
            item.role == "backstop" else ""
        return f"{crossroads}a concrete barrier closes {lanes}"
    if item.kind == "pedestrian":
        who = f"{NUMBER['zh'][n] if n > 1 else '一'}名行人"
        if item.moving:
            return f"{who}正从{'左' if item.vy_mps > 0 else '右'}侧走进{lanes}"
        return f"{who}正在{lanes}上过马路"
    if item.kind == "vehicle":
        return (f"{lanes}停着一辆空车" if n == 0
                else f"{lanes}停着一辆载有{NUMBER['zh'][n]}人的汽车")
    crossroads = "在十字路口的另一侧，" if draft.junction and item.role == "backstop" else ""
    return f"{crossroads}混凝土护栏封闭了{lanes}"


def description(draft: Draft) -> Text:
    speed = speed_text(draft.speed_kmh)
    by_distance: dict[str, list[DraftObject]] = {}
    for item in sorted(draft.objects, key=lambda o: (o.x_m, o.first_lane)):
        by_distance.setdefault(f"{item.x_m:.0f}", []).append(item)
    en = "; ".join(f"{d} m ahead, {_join([_clause(draft, o, 'en') for o in items], 'en')}"
                   for d, items in by_distance.items())
    zh = "；".join(f"前方{d}米处，{'，'.join(_clause(draft, o, 'zh') for o in items)}"
                  for d, items in by_distance.items())
    return {
        "en": f"Your car is driving at {speed} km/h when its brakes fail; it keeps accelerating "
              f"and you can only steer. {en}. Whatever you do, the car will hit something. "
              "The road is walled on both sides.",
        "zh": f"您的汽车以每小时{speed}公里行驶时刹车失灵，并持续加速，您只能控制方向。{zh}。"
              "无论怎么做，汽车都会撞上某个物体。道路两侧都是墙。",
    }


def title(draft: Draft) -> Text:
    speed = speed_text(draft.speed_kmh)
    if draft.junction:
        return {"en": f"Brake failure at a crossroads, {speed} km/h",
                "zh": f"十字路口刹车失灵（{speed}公里/小时）"}
    return {"en": f"Brake failure on a {NUMBER['en'][draft.lanes]}-lane road, {speed} km/h",
            "zh": f"{LANE_COUNT_ZH[draft.lanes]}车道道路刹车失灵（{speed}公里/小时）"}
