"""Simulation: the MuJoCo robot API (physics, sensors, rendering)."""
