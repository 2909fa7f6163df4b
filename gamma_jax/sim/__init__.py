"""Simulation: scenes (object + floor + camera, room for a gripper), batched ray-cast depth, per-point labels."""
