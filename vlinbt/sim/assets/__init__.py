"""Generated simulation assets (cabinet, render Panda) and the scripts that generate them."""

__all__: list[str] = []
