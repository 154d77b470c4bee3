"""The public registry of behaviour leaves and subtree templates.

Register a leaf class (a ``py_trees.behaviour.Behaviour`` subclass, built with ``name=`` and the step's
parameters) or a template function (called with the step's parameters, returning the list of
``vlinbt.behaviours.Step`` it expands to) under a name that scenario bindings use::

    from vlinbt.behaviours import register

    @register("Wave")
    class Wave(VlinbtBehaviour): ...

Third-party packages add leaves through the entry-point group ``vlinbt.behaviours``: each entry point names a
module that is imported (its ``@register`` calls run) the first time the registry is looked up.
"""

from __future__ import annotations

from collections.abc import Callable
from importlib import import_module
from importlib.metadata import entry_points
from typing import Any

from vlinbt.errors import ConfigError

__all__ = ["register", "lookup", "available", "load_plugins", "import_module_leaves", "ENTRY_POINT_GROUP"]

ENTRY_POINT_GROUP = "vlinbt.behaviours"
_REGISTRY: dict[str, Any] = {}
_plugins_loaded = False


def register(name: str) -> Callable[[Any], Any]:
    """Class or function decorator adding a leaf or template under ``name``."""

    def deco(obj: Any) -> Any:
        if name in _REGISTRY and _REGISTRY[name] is not obj:
            raise ConfigError(f"behaviour {name!r} is registered twice ({_REGISTRY[name]!r} and {obj!r})")
        _REGISTRY[name] = obj
        return obj

    return deco


def load_plugins() -> None:
    """Import every module named in the ``vlinbt.behaviours`` entry-point group (once)."""
    global _plugins_loaded
    if _plugins_loaded:
        return
    _plugins_loaded = True
    for ep in entry_points(group=ENTRY_POINT_GROUP):
        try:
            ep.load()
        except Exception as exc:  # a broken plugin must not hide which one it was
            raise ConfigError(f"behaviour plugin {ep.name!r} ({ep.value}) failed to load: {exc}") from exc


def lookup(name: str) -> Any:
    load_plugins()
    try:
        return _REGISTRY[name]
    except KeyError:
        raise ConfigError(f"unknown behaviour {name!r} (registered: {', '.join(available())})") from None


def available() -> list[str]:
    load_plugins()
    return sorted(_REGISTRY)


def import_module_leaves(module: str, where: str = "plugins") -> None:
    """Import a module of custom leaves by dotted name (scenario files may list them under ``plugins``).

    Importing runs the module's code: a scenario that lists plugins is trusted like a Makefile. Any failure
    of the import (not found, a relative name, a SyntaxError, an exception the module raises) is one
    ConfigError naming ``where`` and the module.
    """
    if not isinstance(module, str) or not module or module.startswith("."):
        raise ConfigError(f"{where}: {module!r}: expected an absolute dotted module name (no leading '.')")
    try:
        import_module(module)
    except SyntaxError as exc:
        raise ConfigError(
            f"{where}: cannot import behaviour module {module!r}: syntax error in "
            f"{exc.filename or '?'} line {exc.lineno}: {exc.msg}"
        ) from None
    except KeyboardInterrupt:
        raise
    except BaseException as exc:  # anything the module's own code raised while importing, sys.exit too
        raise ConfigError(
            f"{where}: cannot import behaviour module {module!r}: {type(exc).__name__}: {str(exc)[:300]}"
        ) from None
