"""``nested_approx``: compare recorded studies across machines, floats to 1e-12 relative.

TPE's samples go through numpy's ``exp``/``log``, whose last bit depends on the SIMD code path
the CPU takes (AVX-512 or not), so a study recorded on one machine can differ from a re-run on
another in the last digit of a sampled float and nowhere else.
"""

from __future__ import annotations

from typing import Any

import pytest


def nested_approx(value: Any, rel: float = 1e-12) -> Any:
    """``value`` with every float (in lists, tuples and dict values) as ``pytest.approx``.

    Example:
        >>> [1, {"a": 0.1 + 0.2}, "x"] == nested_approx([1, {"a": 0.3}, "x"])
        True
    """
    if isinstance(value, bool) or value is None or isinstance(value, str | int):
        return value
    if isinstance(value, float):
        return pytest.approx(value, rel=rel, abs=0.0)
    if isinstance(value, dict):
        return {k: nested_approx(v, rel) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return type(value)(nested_approx(v, rel) for v in value)
    raise TypeError(f"nested_approx: cannot compare a {type(value).__name__}")
