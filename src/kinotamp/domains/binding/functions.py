"""The Python functions a binding names as ``"module:function"`` (hooks, custom tests, custom
primitives): the form checked when the binding is read (:func:`is_ref`), the function imported when
first used (:func:`resolve`)."""

from __future__ import annotations

import importlib
import sys
from collections.abc import Callable
from functools import cache

from kinotamp.errors import DomainError

__all__ = ["resolve", "is_ref"]


@cache
def resolve(ref: str, folder: str = "") -> Callable:
    """The Python function ``"module:function"`` names; ``folder`` (a domain's own folder) is
    searched first, so a domain may ship its own module beside its binding."""
    mod_name, _, fn = ref.partition(":")
    if folder and folder not in sys.path:
        sys.path.insert(0, folder)
    try:
        mod = importlib.import_module(mod_name)
    except ImportError as e:
        raise DomainError(f"cannot import module '{mod_name}' of '{ref}': {e}") from None
    f = getattr(mod, fn, None)
    if not callable(f):
        raise DomainError(f"module '{mod_name}' has no function '{fn}' (named by '{ref}')")
    return f


def is_ref(v: str) -> bool:
    """Whether ``v`` has the form ``"module:function"`` (dotted module, identifier function)."""
    mod, sep, fn = v.partition(":")
    return bool(sep and mod and fn and fn.isidentifier() and all(p.isidentifier() for p in mod.split(".")))
