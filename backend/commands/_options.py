"""argparse options built from the analysis catalogue's parameter models.

``rtm analyze --max-states``, ``rtm gspn --tol``, ``rtm evaluate
--cycle-bound`` and the others are the fields of
:mod:`backend.analysis.catalogue`'s Params models: one default, one bound and
one description for the CLI and the service's API alike. argparse only turns
the text into a number; :func:`params_from_args` checks it against the model
and a bad value is a UsageError naming the flag (exit code 2).
"""

from __future__ import annotations

import argparse
import typing
from collections.abc import Iterable
from typing import Any, TypeVar

from pydantic import ValidationError

from backend.analysis.catalogue import Params, named_error
from backend.commands._common import UsageError, add_net_command
from backend.petri.errors import NetError

P = TypeVar("P", bound=Params)


def flag(name: str) -> str:
    """The command-line flag of a parameter: ``max_states`` -> ``--max-states``."""
    return "--" + name.replace("_", "-")


def _number(kind: type) -> Any:
    def parse(text: str) -> int | float:
        try:
            return kind(text)
        except ValueError:
            what = "an integer" if kind is int else "a number"
            raise argparse.ArgumentTypeError(f"not {what}: {text!r}") from None

    parse.__name__ = kind.__name__  # argparse names the type in its message
    return parse


def add_options(
    parser: argparse.ArgumentParser,
    model: type[Params],
    names: Iterable[str],
    required: Iterable[str] = (),
    metavar: dict[str, str] | None = None,
) -> None:
    """Add ``--name`` for each of ``names``, a number or choice field of ``model``.

    The default and the help come from the field; a ``required`` option has
    no default (the command insists on it, the API's default aside).
    """
    must = set(required)
    for name in names:
        field = model.model_fields[name]
        args = [a for a in typing.get_args(field.annotation) if a is not type(None)]
        base = field.annotation if not args else args[0]
        choices = None
        parse = None
        if typing.get_origin(field.annotation) is typing.Literal:
            choices = typing.get_args(field.annotation)
        elif base in (int, float):
            parse = _number(base)
        else:
            raise TypeError(f"{model.__name__}.{name}: no command-line form for {base}")
        text = field.description or ""
        if name not in must and field.default is not None:
            shown = f"{field.default:,}" if base is int else f"{field.default}"
            text += f" (default {shown})"
        parser.add_argument(
            flag(name),
            dest=name,
            help=text,
            choices=choices,
            type=parse,
            required=name in must,
            default=None if name in must else field.default,
            metavar=(metavar or {}).get(name),
        )


def add_state_space_command(
    sub: argparse._SubParsersAction,
    name: str,
    summary: str,
    description: str,
    model: type[Params],
) -> argparse.ArgumentParser:
    """A subcommand that explores the reachable markings of one net
    (``rtm analyze``, ``gspn``, ``reliability``): the net, --json and the
    catalogue's ``--max-states N`` of ``model``."""
    p = add_net_command(sub, name, summary, description)
    add_options(p, model, ["max_states"], metavar={"max_states": "N"})
    return p


def params_from_args(model: type[P], args: argparse.Namespace, **more: Any) -> P:
    """The model from the options ``add_options`` added (and ``more``
    values the command read its own way); UsageError names the flag."""
    values = {n: getattr(args, n) for n in model.model_fields if hasattr(args, n)}
    values.update(more)
    try:
        return model.model_validate(values)
    except ValidationError as err:
        cause = named_error(err)
        if isinstance(cause, NetError):
            name = str(cause.element).removeprefix("params.")
            raise UsageError(f"{flag(name)} {cause.problem}") from None
        raise UsageError(str(err)) from None
