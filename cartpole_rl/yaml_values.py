"""YAML as people write numbers: ``1e-4`` is a float.

PyYAML follows YAML 1.1, where a float needs a dot (``1.0e-4``), so ``lr: 1e-4`` in a sweep
file or ``--set learning_rate=5e-4`` would arrive as the *string* ``'5e-4'``. Every YAML this
package reads (``--set`` values, sweep files, run configs) goes through :func:`load_yaml`,
which is ``yaml.safe_load`` plus YAML 1.2's float syntax.

Example:
    >>> load_yaml("{lr: 5e-4, n: 10, big: 1E6, name: 1e-4x}")
    {'lr': 0.0005, 'n': 10, 'big': 1000000.0, 'name': '1e-4x'}
"""

from __future__ import annotations

import re
from typing import Any

import yaml


class _Loader(yaml.SafeLoader):
    """``SafeLoader`` that also reads ``1e-4``-style floats."""


_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9_]+)[eE][-+]?[0-9]+$"),
    list("-+0123456789."),
)


def load_yaml(text: str) -> Any:
    """``yaml.safe_load(text)``, with ``1e-4``/``5E3`` read as floats."""
    return yaml.load(text, Loader=_Loader)  # a SafeLoader subclass: no arbitrary objects
