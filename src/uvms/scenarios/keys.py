"""Dotted keys with indices into scenario tables (``controller.K_P[0]``) and ``--set`` overrides."""

from __future__ import annotations

import json
import re
import tomllib

from ..errors import ConfigError


def _parse_value(raw: str):
    try:
        return tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        return raw  # a bare word is a string


_KEY_PART = re.compile(r"([A-Za-z_][A-Za-z0-9_-]*)((?:\[\d+\])*)$")


def parse_key(key: str) -> list[str | int]:
    """Split ``a.b[0].c`` into ``["a", "b", 0, "c"]``.

    Raises :class:`ConfigError` naming the key when a part is malformed.
    """
    parts: list[str | int] = []
    for piece in key.strip().split("."):
        m = _KEY_PART.match(piece)
        if not m:
            raise ConfigError(
                f"key {key!r}: {piece!r} is not a name or name[index], "
                "e.g. controller.K_P[0] or trajectory.segments[1].to"
            )
        parts.append(m.group(1))
        parts.extend(int(i) for i in re.findall(r"\[(\d+)\]", m.group(2)))
    return parts


def _walk(data, parts: list, key: str, create: bool):
    node = data
    for i, p in enumerate(parts[:-1]):
        where = repr(key)
        if isinstance(p, int):
            if not isinstance(node, list):
                raise ConfigError(f"key {where}: indexing a {type(node).__name__}, not a list")
            if p >= len(node):
                raise ConfigError(f"key {key!r}: index {p} out of range (length {len(node)})")
            node = node[p]
        else:
            if not isinstance(node, dict):
                raise ConfigError(f"key {key!r}: {p!r} is under a value, not a table")
            if p not in node:
                if not create:
                    raise ConfigError(f"key {key!r}: no {p!r} in the scenario")
                node[p] = [] if isinstance(parts[i + 1], int) else {}
            node = node[p]
    return node


def get_key(data: dict, key: str):
    """The value at a dotted key with indices (``controller.K_P[0]``)."""
    parts = parse_key(key)
    node = _walk(data, parts, key, create=False)
    last = parts[-1]
    try:
        return node[last]
    except (KeyError, IndexError, TypeError):
        raise ConfigError(f"key {key!r}: not present in the scenario") from None


def set_key(data: dict, key: str, value) -> None:
    """Set a dotted key with indices in ``data`` in place; tables are created."""
    parts = parse_key(key)
    node = _walk(data, parts, key, create=True)
    last = parts[-1]
    if isinstance(last, int):
        if not isinstance(node, list):
            raise ConfigError(f"key {key!r}: indexing a {type(node).__name__}, not a list")
        if last >= len(node):
            raise ConfigError(f"key {key!r}: index {last} out of range (length {len(node)})")
        node[last] = value
    else:
        if not isinstance(node, dict):
            raise ConfigError(f"key {key!r}: {parts[-2]!r} is a value, not a table")
        node[last] = value


def apply_overrides(data: dict, overrides: list[str]) -> dict:
    """Apply ``dotted.key=value`` overrides (values in TOML syntax) to a copy.

    Keys may index lists: ``controller.K_P[0]=0.8``,
    ``trajectory.segments[0].to=[...]``.
    """
    data = json.loads(json.dumps(data))
    for item in overrides:
        if "=" not in item:
            raise ConfigError(f"--set {item!r}: expected dotted.key=value, e.g. controller.T=0.002")
        key, raw = item.split("=", 1)
        if not key.strip():
            raise ConfigError(f"--set {item!r}: empty key")
        try:
            set_key(data, key, _parse_value(raw.strip()))
        except ConfigError as exc:
            raise ConfigError(f"--set {item!r}: {exc}") from None
    return data
