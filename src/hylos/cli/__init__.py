"""hylos.cli."""
