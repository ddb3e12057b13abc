"""Everything about grids and worlds, pure numpy/OpenCV (no I/O beyond world and map files)."""
