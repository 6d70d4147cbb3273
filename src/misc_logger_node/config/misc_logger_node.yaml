# misc_logger parameters (ROS 2 params file). Generated from the node's Param rows
# by .venv/bin/python scripts/gen_params.py: change a row, not this file, and run it again.
#   misc_logger_node --ros-args --params-file misc_logger_node.yaml \
#       -p session.participant_id:=P07 -p session.condition:=test-track -p session.session_number:=2
#   The session is set per run.
#   Read-only (set at start-up) unless its comment says "changeable at run time".
# "/**": any node started with this file takes these values, renamed (__node:=) or not
/**:
  ros__parameters:
    # Participant id, e.g. P07 (required; must match session.participant_id_pattern).
    session.participant_id: ""
    # Regular expression the participant id must match in full.
    session.participant_id_pattern: "^P\\d{2,3}$"
    # Condition of this run (required), one of session.conditions, e.g. on-road or
    # test-track.
    session.condition: ""
    # Allowed conditions.
    session.conditions: ["on-road", "test-track", "generated"]
    # Session number of this participant (1, 2, ...).
    #   range 1 to 1000
    session.session_number: 1
    # Planned ride length [s]; prompts run to it and the series is filled to it.
    #   range 1 to 86400
    session.planned_duration_s: 1500.0
    # Run id (file-name safe); empty = <participant>-s<session>-<condition>-<UTC start>.
    session.run_id: ""
    # Time between MISC prompts [s].
    #   range 1 to 3600
    prompt.period_s: 60.0
    # A rating within this time after a prompt answers it [s] (< prompt.period_s).
    #   range 0.1 to 3600
    prompt.window_s: 20.0
    # A MISC rating at or above this level aborts and ends the run.
    #   range 1 to 10
    stop.level: 6
    # The stop key must be pressed again within this time [s]; 0 = a single press stops.
    #   range 0 to 30
    stop.confirm_s: 3.0
    # The same key (or keypad value) again within this time is a bounce and ignored [s].
    #   range 0 to 5
    input.debounce_s: 0.25
    # Two different keys within this time are refused as two keys at once [s] (<
    # input.debounce_s).
    #   range 0 to 1
    input.chord_s: 0.08
    # Report a wall-clock step larger than this [s].
    #   range 0 to 3600
    clock.jump_threshold_s: 1.0
    # Report ticks further apart than this [s].
    #   range 0.1 to 3600
    clock.stall_threshold_s: 2.0
    # Directory for the run files (event log, series CSV, summary CSV/JSON); created if
    # missing.
    output.dir: "~/road2track/misc"
    # Terminal UI: auto (if stdin and stdout are a terminal), terminal (required), none.
    ui.mode: "auto"
    # Prompt beep: auto (audio player if present, else terminal bell), sound, bell, none.
    beep.mode: "auto"
    # Player command with {wav}, e.g. "paplay --device=cabin {wav}"; empty = first of paplay,
    # pw-play, aplay, afplay.
    beep.command: ""
    # WAV file for the beep; empty = a generated 880 Hz tone.
    beep.wav: ""
    # Start the run when the node starts; false = on Enter in the terminal UI.
    run.autostart: true
    # Shut the node down once the run has ended and its files are written.
    run.exit_on_end: false
    # Rate of the session update (prompts, key handling) [Hz].
    #   range 2 to 200
    tick.rate_hz: 20.0
