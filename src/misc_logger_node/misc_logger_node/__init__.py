"""MISC logger: experimenter ratings, minute prompts, NDRT counts and the stop rule."""
