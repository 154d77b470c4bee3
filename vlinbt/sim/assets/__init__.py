"""Simulation assets: the cabinet URDF generated from its model (``make_cabinet``, at run time into a temporary file) and the render Panda with the script that generates it."""

__all__: list[str] = []
