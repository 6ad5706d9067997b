import os
import sys

os.environ.setdefault("MPLBACKEND", "Agg")
os.environ.setdefault("MUJOCO_GL", "egl")
# the CLI called in-process compiles its kernels here (a first run of a one-off command would
# otherwise switch this process to the interpreted path and start a background warm-up)
os.environ.setdefault("HYLOS_BACKGROUND_COMPILE", "0")
sys.path.insert(0, os.path.dirname(__file__))
