"""Generated simulation assets (cabinet, render Panda) and the scripts that generate them."""
