"""hylos.sim."""
