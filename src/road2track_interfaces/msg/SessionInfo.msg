# Session metadata stamped into every message of a run.
string participant_id
string condition            # e.g. on-road, test-track
uint32 session_number
float64 planned_duration_s
string run_id
string state                # "" before the run, running, completed, terminated, incomplete
string end_reason           # why the run ended (motion_sickness.misc END_* constants); "" while running
