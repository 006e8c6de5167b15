"""
Argument checks shared by the plain-Python modules (no rclpy).

Each returns the value as a float, or raises ``ValueError`` with a message that names the
argument and the rule, the form the nodes pass on to the user.
"""

import math


def finite_number(name: str, value) -> float:
    """Return ``value`` as a float; ValueError naming ``name`` unless it is a finite number."""
    if isinstance(value, bool):
        raise ValueError(f'{name} must be a finite number, got {value!r}')
    try:
        f = float(value)
    except (TypeError, ValueError):
        raise ValueError(f'{name} must be a finite number, got {value!r}') from None
    if not math.isfinite(f):
        raise ValueError(f'{name} must be finite, got {value!r}')
    return f


def positive_number(name: str, value) -> float:
    """Return ``value`` as a float; ValueError naming ``name`` unless it is finite and > 0."""
    f = finite_number(name, value)
    if not f > 0.0:
        raise ValueError(f'{name} must be > 0, got {value!r}')
    return f
