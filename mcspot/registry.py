"""The geometries a run can use, by ``[geometry] kind``: the only list of them.

A geometry class registers itself with ``@register`` (``@register(default=True)`` for the
built-in default run); importing ``mcspot.geometries`` imports every geometry module, and
``import mcspot`` does that. The registry sits beside ``config`` and imports nothing of
mcspot: ``config`` asks it for a kind's settings, the engine for the class to build.
"""
from __future__ import annotations

_GEOMETRIES: dict[str, type] = {}
_DEFAULT: list[str] = []


def register(cls=None, *, default: bool = False):
    """Class decorator: register a geometry under its ``kind``."""
    def add(cls):
        kind = cls.kind
        if kind in _GEOMETRIES and _GEOMETRIES[kind] is not cls:
            raise ValueError(f"geometry kind {kind!r} registered twice")
        _GEOMETRIES[kind] = cls
        if default:
            _DEFAULT[:] = [kind]
        return cls
    return add if cls is None else add(cls)


def kinds() -> tuple[str, ...]:
    """The registered kinds: the default first, then the others in registration order."""
    return tuple(sorted(_GEOMETRIES, key=lambda kind: kind not in _DEFAULT))


def default_kind() -> str:
    if not _DEFAULT:
        raise LookupError("no default geometry registered (import mcspot.geometries)")
    return _DEFAULT[0]


def geometry_class(kind: str) -> type:
    """The class registered as ``kind`` (KeyError if none)."""
    return _GEOMETRIES[kind]
