"""``trainer train`` / ``sweep`` options generated from ``TrainConfig``'s fields: one
``--kebab-case`` option per field, its type, choices, default and help read from the model, so an
option can never drift from the configuration it sets; and ``--algos``, the arms to compare."""

from __future__ import annotations

import argparse
import types
import typing
from typing import Any, Literal

from pydantic.fields import FieldInfo

from dilemma_contract.training_config import TrainConfig
from dilemma_contract.vocabulary import ALGORITHMS

METAVARS: dict[str, tuple[str, ...]] = {"image_size": ("WIDTH", "HEIGHT")}
"""Names of the values of options that take several."""


def option_name(field: str) -> str:
    return "--" + field.replace("_", "-")


def _without_none(annotation: Any) -> Any:
    """``X | None`` -> ``X`` (an unset optional field keeps its default, None)."""
    if typing.get_origin(annotation) in (typing.Union, types.UnionType):
        rest = [a for a in typing.get_args(annotation) if a is not type(None)]
        if len(rest) == 1:
            return rest[0]
    return annotation


def argument_kind(name: str, annotation: Any) -> dict[str, Any]:
    """argparse keywords for a field of this type: choices of a ``Literal``, a flag pair for a
    ``bool``, several values for a tuple."""
    annotation = _without_none(annotation)
    origin, args = typing.get_origin(annotation), typing.get_args(annotation)
    if origin is Literal:
        return {"choices": args, "type": type(args[0])}
    if annotation is bool:
        return {"action": argparse.BooleanOptionalAction}
    if origin is tuple:
        if len(args) == 2 and args[1] is Ellipsis:
            return {"type": args[0], "nargs": "+"}
        return {"type": args[0], "nargs": len(args), "metavar": METAVARS.get(name)}
    if annotation in (int, float, str):
        return {"type": annotation}
    raise TypeError(f"{name}: no command-line form for a field of type {annotation!r}")


def _shown(default: Any) -> str:
    if isinstance(default, tuple):
        return " ".join(map(str, default))
    return str(default)


def _help(field: FieldInfo) -> str:
    text = (field.description or "").replace("%", "%%")  # argparse formats help with %
    if field.default is None:  # the description says what unset means
        return text
    return f"{text} (default: {_shown(field.default)})"


def add_config_options(parser: argparse.ArgumentParser) -> None:
    """One option per config field; an option not given keeps the file's or default value."""
    for name, field in TrainConfig.model_fields.items():
        kind = {k: v for k, v in argument_kind(name, field.annotation).items() if v is not None}
        parser.add_argument(option_name(name), dest=name, default=argparse.SUPPRESS,
                            help=_help(field), **kind)


def given_fields(args: argparse.Namespace) -> list[str]:
    """The config fields given on the command line."""
    return [name for name in TrainConfig.model_fields if hasattr(args, name)]


def config_from_args(args: argparse.Namespace, base: TrainConfig | None = None) -> TrainConfig:
    """The base config (file or defaults) overridden by every option given on the command line."""
    changes = {}
    for name in given_fields(args):
        value = getattr(args, name)
        changes[name] = tuple(value) if isinstance(value, list) else value
    return (base or TrainConfig()).with_changes(**changes)


def split_list(text: str) -> list[str]:
    """A comma-separated option's items."""
    return [item.strip() for item in text.split(",") if item.strip()]


def parse_algos(text: str) -> tuple[str, ...]:
    """``--algos rawlsian,dqn``: known algorithm names, at least one."""
    algos = split_list(text)
    unknown = [a for a in algos if a not in ALGORITHMS]
    if unknown or not algos:
        raise ValueError(f"--algos: unknown {', '.join(unknown) or '(none given)'}; "
                         f"known: {', '.join(ALGORITHMS)}")
    return tuple(algos)
