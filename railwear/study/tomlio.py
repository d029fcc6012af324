"""The TOML writer of the study configuration (:func:`to_toml`; :meth:`StudyConfig.to_toml`).

Hand-written because the config's tables are written as the user writes them: sections
in order, their sub-tables as ``[section.sub]`` and the load cases as ``[[case]]`` after the
sections (``tomli-w`` writes short arrays of tables inline, ``case = [{...}]``, and the
arrays over several lines). Values are booleans, integers, finite floats, strings and
arrays of them; None entries are left out (the config's "not given"), a non-finite float
or another type raises :class:`~railwear.errors.ConfigError`.
"""

from __future__ import annotations

import json
import math

from ..errors import ConfigError

__all__ = ["to_toml", "array_of_tables"]


def _toml_value(v):
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v) or math.isinf(v):
            raise ConfigError(f"config: cannot write non-finite value {v!r} to TOML")
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise ConfigError(f"config: cannot write {type(v).__name__} to TOML")


def to_toml(d: dict) -> str:
    """Write a nested dict of sections (and sub-tables) as TOML text (None values are omitted)."""
    lines = []

    def table(prefix, t):
        scalars = {k: v for k, v in t.items() if not isinstance(v, dict) and v is not None}
        subs = {k: v for k, v in t.items() if isinstance(v, dict)}
        lines.append(f"[{prefix}]")
        for k, v in scalars.items():
            lines.append(f"{k} = {_toml_value(v)}")
        lines.append("")
        for k, v in subs.items():
            table(f"{prefix}.{k}", v)

    for sec, t in d.items():
        if sec != "case":
            table(sec, t)
    if d.get("case"):  # the [[case]] array of tables, after the sections
        lines.append(array_of_tables("case", d["case"]))
    return "\n".join(lines)


def array_of_tables(name: str, rows) -> str:
    """``rows`` (dicts of values) as the TOML array of tables ``[[name]]`` (None values are omitted)."""
    lines = []
    for row in rows:
        lines.append(f"[[{name}]]")
        for k, v in row.items():
            if v is not None:
                lines.append(f"{k} = {_toml_value(v)}")
        lines.append("")
    return "\n".join(lines)
