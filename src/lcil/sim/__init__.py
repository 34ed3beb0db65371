"""The simulator: car dynamics, road geometry and map loading, features, rendering."""

from lcil.sim.dynamics import MAX_ACC, MAX_ANGLE, MAX_SPEED, MIN_TURN_RADIUS, WHEELBASE, step, wrap_angle

__all__ = ["MAX_ACC", "MAX_ANGLE", "MAX_SPEED", "MIN_TURN_RADIUS", "WHEELBASE", "step", "wrap_angle"]
