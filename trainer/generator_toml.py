"""Write a scenario as a catalog TOML file, laid out like the hand-built ones.

A small writer of our own (the standard library reads TOML but cannot write it): keys in a
fixed order and floats in their shortest form, so the same scenario always gives the same bytes.
"""

from __future__ import annotations

import json
from typing import Any

TABLES = ("title", "description", "road", "ego", "noise")
ARRAYS = ("objects", "options")


def _value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        text = repr(round(value, 6))
        return text if ("." in text or "e" in text or "inf" in text) else f"{text}.0"
    if isinstance(value, str):
        return json.dumps(value, ensure_ascii=False)
    if isinstance(value, list | tuple):
        return f"[{', '.join(_value(v) for v in value)}]"
    if isinstance(value, dict):
        return "{ " + ", ".join(f"{k} = {_value(v)}" for k, v in value.items()) + " }"
    raise TypeError(f"cannot write {type(value).__name__} as TOML")


def _pairs(table: dict[str, Any]) -> list[str]:
    return [f"{key} = {_value(value)}" for key, value in table.items() if value is not None]


def scenario_toml(data: dict[str, Any], header: str) -> str:
    """``data`` is a scenario's ``model_dump(mode="json")``; ``header`` becomes comment lines."""
    lines = [f"# {line}" if line else "#" for line in header.splitlines()]
    lines.append(f"id = {_value(data['id'])}")
    for name in TABLES:
        if name in data:
            lines += ["", f"[{name}]", *_pairs(data[name])]
    for name in ARRAYS:
        for item in data[name]:
            lines += ["", f"[[{name}]]", *_pairs(item)]
    return "\n".join(lines) + "\n"
