"""hylos.model."""
