"""DBC-driven CAN bridge between the suite and the vehicle's path follower and bus."""
