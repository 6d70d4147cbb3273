"""One-way relay from the vehicle graph to the experimenter domain (MSDV, MISC, bus status)."""
