"""Command-line options generated from a config dataclass: one field, one docstring, one option.

A field's docstring is the string literal right under it (the convention of every config
class here); `field_docs` reads them once from the class's source with `ast`.
`config_options(Config)` turns each scalar field (str, int, float) into a typer option
`--field-name` whose help is that docstring (or the class's `option_help()`, where it has
one and names the field) and whose default is None ("the preset's value"); the command
receives the options given as one `settings` dict.

```python
@app.command()
@config_options(TrainConfig, required=("algo", "experiment"))
def train(settings: dict, out: str = typer.Option(...)) -> None:
    config = make_config(**settings)
```
"""

from __future__ import annotations

import ast
import dataclasses
import functools
import inspect
import itertools
import textwrap
import typing
from collections.abc import Callable, Iterable
from typing import Any

import typer

#: Field types that become options (tuples, mappings and the like stay config-only).
SCALARS = (str, int, float)


@functools.cache
def field_docs(cls: type) -> dict[str, str]:
    """{field name: its docstring} of a dataclass, read from its source."""
    tree = ast.parse(textwrap.dedent(inspect.getsource(cls)))
    node = tree.body[0]
    if not isinstance(node, ast.ClassDef):
        raise TypeError(f"{cls!r} is not a class defined by a class statement")
    body = node.body
    docs = {}
    for node, after in itertools.pairwise(body):
        if (
            isinstance(node, ast.AnnAssign)
            and isinstance(node.target, ast.Name)
            and isinstance(after, ast.Expr)
            and isinstance(after.value, ast.Constant)
            and isinstance(after.value.value, str)
        ):
            docs[node.target.id] = " ".join(inspect.cleandoc(after.value.value).split())
    return docs


def option_name(field: str) -> str:
    """The option of a field: `batch_size` → `--batch-size`."""
    return "--" + field.replace("_", "-")


def scalar_fields(cls: type) -> list[tuple[str, type]]:
    """(name, type) of the dataclass's fields that become options, in field order."""
    hints = typing.get_type_hints(cls)
    return [(f.name, hints[f.name]) for f in dataclasses.fields(cls) if hints[f.name] in SCALARS]


def config_options(cls: type, required: Iterable[str] = ()) -> Callable[[Callable[..., Any]], Callable[..., Any]]:
    """Decorator: the command gets an option per scalar field of `cls` (see the module docstring).

    Options in `required` must be given; the others default to None and are left out of
    `settings` when not given. The command's own parameters (all but `settings`) follow them.
    """
    required = set(required)

    def decorate(fn: Callable[..., Any]) -> Callable[..., Any]:
        hints = typing.get_type_hints(fn)
        own = [
            p.replace(annotation=hints.get(p.name, p.annotation))
            for p in inspect.signature(fn).parameters.values()
            if p.name != "settings"
        ]
        docs = {**field_docs(cls), **(cls.option_help() if hasattr(cls, "option_help") else {})}
        fields = scalar_fields(cls)
        generated = []
        for name, kind in fields:
            needed = name in required
            option = typer.Option(
                ... if needed else None, option_name(name), help=docs.get(name, ""), show_default=False
            )
            generated.append(
                inspect.Parameter(
                    name, inspect.Parameter.KEYWORD_ONLY, default=option, annotation=kind if needed else kind | None
                )
            )
        names = {name for name, _ in fields}

        @functools.wraps(fn)
        def command(**kwargs: Any) -> Any:
            given = {k: kwargs.pop(k) for k in list(kwargs) if k in names}
            settings = {k: v for k, v in given.items() if v is not None}
            return fn(settings=settings, **kwargs)

        params = generated + [p.replace(kind=inspect.Parameter.KEYWORD_ONLY) for p in own]
        typing.cast(Any, command).__signature__ = inspect.Signature(params)  # what typer reads
        command.__annotations__ = {p.name: p.annotation for p in params}
        return command

    return decorate
