"""Names of a package imported when first used (PEP 562), so that importing the package,
or one light module of it, does not import its heavy neighbours."""

from __future__ import annotations

import importlib
from collections.abc import Callable
from typing import Any


def lazy_names(package: str, names: dict[str, str], namespace: dict[str, Any],
               modules: tuple[str, ...] = ()
               ) -> tuple[Callable[[str], Any], Callable[[], list[str]]]:
    """A package's ``__getattr__`` and ``__dir__`` for ``names``: public name -> the
    module (relative to ``package``) that defines it; a name in ``modules`` is that module
    itself (``"analysis": ".analysis"``). A resolved name is kept in ``namespace`` (the
    package's globals), so each is imported once. No name may be that of a submodule
    holding a function of the same name: importing the submodule would rebind it."""

    def __getattr__(name: str) -> Any:
        where = names.get(name)
        if where is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        module = importlib.import_module(where, package)
        value = module if name in modules else getattr(module, name)
        namespace[name] = value
        return value

    def __dir__() -> list[str]:
        return sorted(set(namespace) | set(names))

    return __getattr__, __dir__
