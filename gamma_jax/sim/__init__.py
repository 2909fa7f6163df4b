"""Simulation: scenes (object + floor + camera, room for a gripper), batched ray-cast depth, per-point labels."""

import contextlib
import sys

# mujoco.mjx prints "Failed to import warp ..." to stdout when the optional warp backend is absent; the CLI's stdout
# carries JSON, so that import's chatter goes to stderr.
with contextlib.redirect_stdout(sys.stderr):
    from mujoco import mjx  # noqa: F401
