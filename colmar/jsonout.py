"""Strict JSON out, so jq, JavaScript and pandas read every file and line COLMAR writes.

Python's `json` writes nan and inf as `NaN` / `Infinity`, which RFC 8259 parsers reject. COLMAR's
metrics are nan where undefined (no observed test pixel, LPIPS on images under 32 px) and inf for a
perfect view; both are written as `null`.
"""

from __future__ import annotations

import json
import math


def finite_or_none(value):
    """`value` with every non-finite float (in nested dicts, lists and tuples) replaced by None."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {key: finite_or_none(item) for key, item in value.items()}
    if isinstance(value, (list, tuple)):
        return [finite_or_none(item) for item in value]
    return value


def dumps(value, **kwargs) -> str:
    """json.dumps with nan/inf written as null; anything else it cannot write still raises."""
    return json.dumps(finite_or_none(value), allow_nan=False, **kwargs)
