"""hylos.report."""
