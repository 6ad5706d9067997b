"""hylos.control."""
