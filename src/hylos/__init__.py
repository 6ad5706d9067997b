"""hylos: stability and traction of wheel-legged vehicles."""

__version__ = "0.1.0"
