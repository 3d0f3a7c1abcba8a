"""Scenario TOML: parse text into a table, and write a table back as TOML that loads to it.

The round trip is exact: ``parse_toml(to_toml(d)) == d`` for a scenario dict
``d`` without ``None`` values (``None`` means "the default" and is left out).
"""

from __future__ import annotations

import json
import math
import tomllib

from ..errors import ConfigError


def parse_toml(text: str, source: str = "<string>") -> dict:
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{source}: not valid TOML: {exc}") from None


def to_toml(data: dict) -> str:
    """A scenario dict (``Scenario.model_dump``) as TOML text that loads back to it.

    ``None`` values are left out (they mean "the default").
    """

    def scalar(v) -> str:
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, int):
            return str(v)
        if isinstance(v, float):
            if math.isnan(v):
                return "nan"
            if math.isinf(v):
                return "inf" if v > 0 else "-inf"
            return repr(v)
        if isinstance(v, str):
            return json.dumps(v, ensure_ascii=False)
        if isinstance(v, list | tuple):
            return "[" + ", ".join(scalar(x) for x in v) + "]"
        raise TypeError(f"cannot write {type(v).__name__} to TOML")

    def is_table_list(v) -> bool:
        return isinstance(v, list) and bool(v) and all(isinstance(x, dict) for x in v)

    lines: list[str] = []

    def table(d: dict, prefix: str) -> None:
        for k, v in d.items():
            if v is not None and not isinstance(v, dict) and not is_table_list(v):
                lines.append(f"{k} = {scalar(v)}")
        for k, v in d.items():
            name = f"{prefix}.{k}" if prefix else k
            if isinstance(v, dict):
                lines.extend(["", f"[{name}]"])
                table(v, name)
            elif is_table_list(v):
                for item in v:
                    lines.extend(["", f"[[{name}]]"])
                    table(item, name)

    table(data, "")
    return "\n".join(lines) + "\n"
