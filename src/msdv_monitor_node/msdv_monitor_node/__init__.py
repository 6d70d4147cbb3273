"""Live running MSDV (ISO 2631-1) from the vehicle state topic, and the watch view."""
