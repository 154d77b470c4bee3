"""The object catalogue as perception reads it: class sizes, shapes and colour windows.

The catalogue is the world model's (``vlinbt.catalogue``): the built-in classes of ``catalogue.yaml`` with a
scenario's own merged over them, handed to perception in ``PerceptionConfig.catalogue``. It is static prior
knowledge, like a product database: what a mouse looks like and how big it is. ``ClassModel`` is the name
perception's modules use for one class.
"""

from __future__ import annotations

from vlinbt.catalogue import (
    BUILTIN_CATALOGUE_PATH,
    Catalogue,
    ColourModel,
    ObjectClass,
    builtin_catalogue,
    load_catalogue,
)

__all__ = [
    "ColourModel",
    "ClassModel",
    "Catalogue",
    "load_catalogue",
    "builtin_catalogue",
    "DEFAULT_CATALOGUE_PATH",
]

DEFAULT_CATALOGUE_PATH = BUILTIN_CATALOGUE_PATH
ClassModel = ObjectClass
