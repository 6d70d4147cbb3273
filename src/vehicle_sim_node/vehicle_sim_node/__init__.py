"""A simulated vehicle on the CAN bus: path follower on the bicycle model and the 50 Hz vehicle bus."""
