"""Strict JSON for every ``--json`` output: NaN and infinities become ``null``.

Python's ``json.dumps`` writes ``NaN`` / ``Infinity``, which strict parsers (``jq``,
JavaScript, ``json.loads(..., parse_constant=...)``) reject. :func:`dumps` replaces every
non-finite float (also numpy scalars and arrays) by ``None`` and then serialises with
``allow_nan=False``, so a forgotten case fails loudly instead of printing ``NaN``. A result
record (:mod:`bslip_ros.results`) prints as its JSON document, and every top-level object
starts with ``schema_version`` (:func:`bslip_ros.results.document`, docs/results.md).
"""

from __future__ import annotations

import json
import math
from typing import Any

import numpy as np

from bslip_ros.results import document


def strict(obj: Any) -> Any:
    """``obj`` with numpy values as Python ones and non-finite floats as None."""
    if isinstance(obj, dict):
        return {str(k): strict(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [strict(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return strict(obj.tolist())
    if isinstance(obj, np.generic):
        return strict(obj.item())
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def dumps(obj: Any, **kwargs: Any) -> str:
    """Strict JSON text of the document of ``obj`` (see module docstring)."""
    return json.dumps(strict(document(obj)), allow_nan=False, **kwargs)
