"""Configuration text changed value by value, its comments and layout kept.

The tuner, the studies and the tests derive variants of a configuration.  They change values
through :func:`with_values`, which edits the TOML document (tomlkit) rather than its lines, so
a comment, a table header or an overlay (``extends``) cannot be broken by a pattern, and the
result is validated before it is returned.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

import tomlkit

from arva_es.errors import ConfigError

from .config import parse_config, schema_tables


def key_path(name: str) -> str:
    """The dotted path of a configuration key: ``alpha_max`` -> ``es.alpha_max``.

    A dotted name is returned as it is; a bare one must name exactly one field of the schema.

    Raises
    ------
    ConfigError
        No field, or more than one, has that name.
    """
    if "." in name:
        return name
    hits = [f"{table}.{name}" for table, tp in schema_tables().items()
            if name in {f.name for f in dataclasses.fields(tp)}]
    if len(hits) != 1:
        found = f" ({', '.join(hits)})" if hits else ""
        raise ConfigError(f"{name}: {'more than one' if hits else 'no'} configuration key of that "
                          f"name{found}")
    return hits[0]


def with_values(text: str, values: Mapping[str, Any], source: str = "<string>",
                comment: str | None = None) -> str:
    """``text`` with each key of ``values`` set, comments and layout kept, validated.

    Parameters
    ----------
    text : str
        A configuration (a full one or an overlay).
    values : mapping
        Key (dotted, ``es.alpha_max``, or a bare name that the schema has once) -> value.  A
        key the document does not set (an overlay's base sets it) is added to its table.
    source : str
        Where ``text`` came from (resolves a relative ``extends``; messages).
    comment : str, optional
        The comment of every line written (``tuned``), instead of the line's own.

    Returns
    -------
    str
        The new TOML text; :func:`~arva_es.design.config.parse_config` accepts it.

    Raises
    ------
    ConfigError
        An unknown key, or a value the schema refuses.
    """
    doc = tomlkit.parse(text)
    effective = parse_config(text, source=source)
    for name, value in values.items():
        table_name, key = key_path(name).split(".", 1)
        in_doc = table_name in doc and key in doc[table_name]
        if not in_doc and getattr(getattr(effective, table_name), key) == value:
            continue                     # an overlay repeats only what it changes
        if table_name not in doc:
            doc[table_name] = tomlkit.table()
        table = doc[table_name]
        new = tomlkit.item(value)
        if key in table:                 # keep the line's comment and spacing
            old = table.item(key)
            new.trivia.indent, new.trivia.comment_ws = old.trivia.indent, old.trivia.comment_ws
            new.trivia.comment, new.trivia.trail = old.trivia.comment, old.trivia.trail
        if comment is not None:
            new.comment(comment)
            new.trivia.comment_ws = "  "
        table[key] = new
    out = tomlkit.dumps(doc)
    parse_config(out, source=source)
    return out
