"""The road2track umbrella CLI (plan, demo, msdv, report, record, replay), MCAP record and replay, bringup parameters."""
