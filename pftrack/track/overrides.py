"""``NAME=VALUE`` strings (``pftrack track --set``, the benches' ``--set``) as ``TrackerSettings`` overrides."""

from __future__ import annotations

import json
from dataclasses import fields

from ..errors import PftrackError
from .tracker import TrackerSettings


def parse_overrides(items) -> dict:
    """``name=value`` strings -> TrackerSettings overrides, typed like the field's default.

    Booleans take ``1``/``0``/``true``/``false``; fields whose default is None or a sequence
    (``weights``, ``couple_arms``, ``stages``) take a JSON value (``[60, 1, 0.3]``, ``null``, ``true``);
    a field that may be None (``prior_min_std_arms``, ``prior_min_std_shins``, ...) takes ``null`` too.

    Raises
    ------
    PftrackError
        An item without ``=``, a name that is not a field, or a value of the wrong type.
    """
    defaults = TrackerSettings()
    known = {f.name for f in fields(TrackerSettings)}
    optional = {f.name for f in fields(TrackerSettings) if "None" in str(f.type)}
    out = {}
    for item in items or ():
        name, sep, value = item.partition("=")
        if not sep or name not in known:
            raise PftrackError(f"--set {item!r}: use NAME=VALUE with a TrackerSettings field")
        cur = getattr(defaults, name)
        if name in optional and value.strip().lower() in ("null", "none"):
            out[name] = None
            continue
        try:
            if cur is None or isinstance(cur, (tuple, list)):
                v = json.loads(value)
                out[name] = tuple(v) if isinstance(v, list) else v
            else:
                out[name] = (value not in ("0", "false", "False")) if isinstance(cur, bool) else type(cur)(value)
        except ValueError:
            kind = "a JSON value" if cur is None or isinstance(cur, (tuple, list)) else f"a value of type {type(cur).__name__}"
            raise PftrackError(f"--set {item!r}: {name} takes {kind}") from None
    return out
