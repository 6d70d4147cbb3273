"""The road2track umbrella CLI, MCAP record and replay, and the bringup parameters."""
