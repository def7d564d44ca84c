"""Public names of a package loaded on first use (a module ``__getattr__``, PEP 562), as scipy does.

``fieldlogs`` and ``antid`` both re-export names of their modules this way, so that importing
the package (or one light module of it, such as an error class) costs none of the imports of
the modules whose names it does not use.
"""
from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping, MutableMapping
from typing import Any


def lazy_exports(namespace: MutableMapping[str, Any], where: Mapping[str, str]
                 ) -> tuple[Callable[[str], Any], Callable[[], list[str]]]:
    """(``__getattr__``, ``__dir__``) of a package whose public name n is ``where[n]``'s attribute n.

    The first access to a name imports its module and stores the value in ``namespace``, so
    later accesses are plain attribute lookups.

    Parameters
    ----------
    namespace : dict
        The package's ``globals()``.
    where : mapping of str to str
        Public name -> the module that defines it.

    Returns
    -------
    getattr, dir : callable
        To assign to the package's ``__getattr__`` and ``__dir__``.

    Examples
    --------
    >>> ns = {"__name__": "pkg"}
    >>> getattr_, dir_ = lazy_exports(ns, {"sqrt": "math"})
    >>> getattr_("sqrt")(4.0), "sqrt" in ns, "sqrt" in dir_()
    (2.0, True, True)
    """
    package = namespace["__name__"]

    def __getattr__(name: str) -> Any:
        try:
            module = where[name]
        except KeyError:
            raise AttributeError(f"module {package!r} has no attribute {name!r}") from None
        value = getattr(importlib.import_module(module), name)
        namespace[name] = value
        return value

    def __dir__() -> list[str]:
        return sorted(set(namespace) | set(where))

    return __getattr__, __dir__
