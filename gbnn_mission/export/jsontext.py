"""``json.dumps(obj, indent=...)``, text for text, without the standard library's slow path.

With an ``indent`` the standard library encodes in pure Python, one generator frame per value:
about 1.5 s for the 4,444 waypoints of a 2 km survey at 2 m written as a .plan and a .geojson.
:func:`dumps` writes the same characters (the standard library's scalar encoders, its separators
``","`` and ``": "``, its layout of empty and nested containers) in a few plain loops: the
exported files stay byte-identical (tests/export/test_jsontext.py compares the two on random
documents). It takes what the exporters put in a document: dicts with string keys, lists,
tuples, str, int, float, bool and None, and :class:`Raw` fragments: the exporters render their
long, uniform lists (waypoints, coordinates) through templates (:func:`positions`), as
``dumps`` would at indent level 0, and the fragment is shifted to its level.
"""

from __future__ import annotations

import json.encoder as _enc

_FLOAT_REPR = float.__repr__
_INT_REPR = int.__repr__
_STR = _enc.encode_basestring_ascii
_INF = float("inf")


class Raw(str):
    """JSON text of one value as :func:`dumps` writes it at indent level 0 (so a ``dumps`` of a
    document holding it writes that text, each line shifted to the value's level)."""

    __slots__ = ()


def _float(o: float, allow_nan: bool) -> str:
    # json.encoder's floatstr
    if o != o:
        text = "NaN"
    elif o == _INF:
        text = "Infinity"
    elif o == -_INF:
        text = "-Infinity"
    else:
        return _FLOAT_REPR(o)
    if not allow_nan:
        raise ValueError("Out of range float values are not JSON compliant: " + repr(o))
    return text


def dumps(obj, *, indent: int = 1, allow_nan: bool = True) -> str:
    """The text of ``json.dumps(obj, indent=indent, allow_nan=allow_nan)`` (ASCII, keys in
    insertion order). Raises ``TypeError`` for a value JSON cannot hold (as ``json.dumps``) and
    ``ValueError`` for NaN or infinity when ``allow_nan`` is False."""
    out: list[str] = []
    add = out.append
    pad = [""]

    def scalar(o) -> str | None:
        t = type(o)
        if t is float:
            return _FLOAT_REPR(o) if o - o == 0.0 else _float(o, allow_nan)
        if t is Raw:
            return None
        if t is str:
            return _STR(o)
        if t is int:
            return _INT_REPR(o)
        if o is None:
            return "null"
        if o is True:
            return "true"
        if o is False:
            return "false"
        # subclasses, in json.encoder's order of tests
        if isinstance(o, str):
            return _STR(o)
        if isinstance(o, int):
            return _INT_REPR(o)
        if isinstance(o, float):
            return _float(o, allow_nan)
        return None

    def value(o, level: int) -> None:
        if type(o) is Raw:
            add(o.replace("\n", newline(level)) if level else o)
            return
        text = scalar(o)
        if text is not None:
            add(text)
            return
        if isinstance(o, (list, tuple)):
            if not o:
                add("[]")
                return
            inner = newline(level + 1)
            add("[")
            first = True
            for v in o:
                add(inner if first else "," + inner)
                first = False
                t = scalar(v)
                if t is None:
                    value(v, level + 1)
                else:
                    add(t)
            add(newline(level))
            add("]")
        elif isinstance(o, dict):
            if not o:
                add("{}")
                return
            inner = newline(level + 1)
            add("{")
            first = True
            for k, v in o.items():
                add(inner if first else "," + inner)
                first = False
                add(key(k))
                add(": ")
                t = scalar(v)
                if t is None:
                    value(v, level + 1)
                else:
                    add(t)
            add(newline(level))
            add("}")
        else:
            raise TypeError(f"Object of type {type(o).__name__} is not JSON serializable")

    def key(k) -> str:
        if isinstance(k, str):
            return _STR(k)
        if isinstance(k, float):
            return '"' + _float(k, allow_nan) + '"'
        if k is True or k is False or k is None:
            return '"' + {True: "true", False: "false", None: "null"}[k] + '"'
        if isinstance(k, int):
            return '"' + _INT_REPR(k) + '"'
        raise TypeError(f"keys must be str, int, float, bool or None, not {type(k).__name__}")

    def newline(level: int) -> str:
        while len(pad) <= level:
            pad.append("\n" + " " * (indent * len(pad)))
        return pad[level] if level else "\n"

    value(obj, 0)
    return "".join(out)


def scalar_text(o, *, allow_nan: bool = True) -> str:
    """One number, string, bool or None as ``json.dumps`` writes it."""
    t = type(o)
    if t is float:
        return _FLOAT_REPR(o) if o - o == 0.0 else _float(o, allow_nan)
    if t is int:
        return _INT_REPR(o)
    if t is str:
        return _STR(o)
    if o is True:
        return "true"
    if o is False:
        return "false"
    if o is None:
        return "null"
    return dumps(o, allow_nan=allow_nan)


def positions(points, *, indent: int = 1, allow_nan: bool = True) -> Raw:
    """A list of positions (each a sequence of numbers, e.g. (x, y) pairs) as :func:`dumps`
    writes it at level 0: ``[`` then each position as a list one level in, ``]``."""
    if not len(points):
        return Raw("[]")
    one, two = " " * indent, " " * (2 * indent)
    sep = ",\n" + two

    def num(v) -> str:
        return _FLOAT_REPR(v) if type(v) is float and v - v == 0.0 else scalar_text(v, allow_nan=allow_nan)

    r = _FLOAT_REPR  # num() in place for pairs (tracks, rings): no call per finite float
    body = []
    add = body.append
    for p in points:
        if len(p) == 2:
            x, y = p
            add(f"{one}[\n{two}{r(x) if type(x) is float and x - x == 0.0 else num(x)},\n"
                f"{two}{r(y) if type(y) is float and y - y == 0.0 else num(y)}\n{one}]")
        elif len(p):
            add(f"{one}[\n{two}" + sep.join(map(num, p)) + f"\n{one}]")
        else:
            add(one + "[]")
    return Raw("[\n" + ",\n".join(body) + "\n]")


def array(fragments, *, indent: int = 1) -> Raw:
    """A list of :class:`Raw` values (each as :func:`dumps` writes it at level 0) as :func:`dumps`
    writes the list at level 0: each value shifted one level in by one ``replace`` over them all
    (the exporters' thousands of waypoints), not one per value."""
    if not fragments:
        return Raw("[]")
    one = " " * indent
    return Raw("[\n" + one + ",\n".join(fragments).replace("\n", "\n" + one) + "\n]")


def geometry(mapped: dict, *, indent: int = 1) -> dict:
    """A GeoJSON geometry dict (``shapely.geometry.mapping``) with its lists of positions as
    :func:`positions` fragments: the same text from :func:`dumps`, written faster."""
    def walk(c):
        if isinstance(c, (list, tuple)) and c and isinstance(c[0], (list, tuple)):
            if c[0] and not isinstance(c[0][0], (list, tuple)):
                return positions(c, indent=indent)
            return [walk(x) for x in c]
        return c
    out = dict(mapped)
    if "coordinates" in out:
        out["coordinates"] = walk(out["coordinates"])
    if "geometries" in out:
        out["geometries"] = [geometry(g, indent=indent) for g in out["geometries"]]
    return out
