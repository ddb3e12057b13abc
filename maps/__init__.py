"""Everything about grids and worlds, pure numpy/OpenCV (no I/O beyond reading worlds)."""
