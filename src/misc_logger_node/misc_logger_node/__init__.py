"""MISC logger: experimenter ratings, minute prompts, NDRT counts, carry-forward rules and the stop rule."""
