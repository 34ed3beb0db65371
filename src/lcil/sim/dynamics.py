"""Monicar's kinematic bicycle, vectorised over N cars.

State ⟨x, y, θ, v⟩ per car: position in pixels (x right, y down the screen), heading θ in
radians with θ = 0 pointing down the screen (+y) and θ = +π/2 pointing right (+x), speed
v in pixels per step. One call advances every car by one step; there is no dt.

Positive steering (a[1] > 0) increases θ, which turns the car to its left (counter-clockwise
on the screen). The same function serves the Gymnasium env, the expert, rollouts of
trained policies and the benchmarks.
"""

from __future__ import annotations

from typing import overload

import numpy as np

MAX_ACC = 1.0  # px / step^2 at a[0] = 1
MAX_ANGLE = np.pi / 6  # rad, steering angle at |a[1]| = 1
WHEELBASE = 50.0  # px
MAX_SPEED = 20.0  # px / step
#: Smallest turning radius the car can drive, at full lock: ≈ 86.6 px.
MIN_TURN_RADIUS = WHEELBASE / np.tan(MAX_ANGLE)
CAR_LENGTH = 40.0  # px, bumper to bumper (drawn cars, collisions: lcil.sim.traffic)
CAR_WIDTH = 20.0  # px (a map's lanes must be wider: lcil.sim.mapfile)


@overload
def wrap_angle(theta: float) -> float: ...
@overload
def wrap_angle(theta: np.ndarray) -> np.ndarray: ...
def wrap_angle(theta: float | np.ndarray) -> float | np.ndarray:
    """Wrap angles to [-π, π): a float (a numpy scalar) for a float, an array for an array."""
    wrapped: float | np.ndarray = (np.asarray(theta) + np.pi) % (2 * np.pi) - np.pi
    return wrapped


def step(states: np.ndarray, actions: np.ndarray) -> np.ndarray:
    """Advance N cars by one step.

    `states` is (N, 4) ⟨x, y, θ, v⟩, `actions` is (N, 2) ⟨acceleration, steering⟩ in
    [-1, 1] (values outside are clipped). Returns a new (N, 4) array of the same dtype;
    the inputs are not modified. A NaN or infinite action raises ValueError, since it
    would silently poison every later state.
    """
    states = np.asarray(states)
    actions = np.asarray(actions)
    if states.ndim != 2 or states.shape[1] != 4:
        raise ValueError(f"states must have shape (N, 4), got {states.shape}")
    if actions.shape != (states.shape[0], 2):
        raise ValueError(f"actions must have shape ({states.shape[0]}, 2), got {actions.shape}")
    if not np.all(np.isfinite(actions)):
        bad = np.flatnonzero(~np.all(np.isfinite(actions), axis=1))
        raise ValueError(f"actions contain NaN or inf for car(s) {bad[:10].tolist()}")
    a = np.clip(actions, -1.0, 1.0)
    x, y, theta, v = states[:, 0], states[:, 1], states[:, 2], states[:, 3]
    v_new = np.clip(v + a[:, 0] * MAX_ACC, 0.0, MAX_SPEED)
    theta_new = wrap_angle(theta + v_new * np.tan(a[:, 1] * MAX_ANGLE) / WHEELBASE)
    out = np.empty_like(states)
    out[:, 0] = x + v_new * np.sin(theta_new)
    out[:, 1] = y + v_new * np.cos(theta_new)
    out[:, 2] = theta_new
    out[:, 3] = v_new
    return out
