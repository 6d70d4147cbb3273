"""A simulated vehicle on the CAN bus: bicycle-model path follower and 50 Hz bus."""
