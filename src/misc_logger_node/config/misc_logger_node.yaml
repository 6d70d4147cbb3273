# MISC logger parameters (ROS params-file format). Set the session on the command line per run:
#   misc_logger_node --ros-args --params-file misc_logger_node.yaml \
#     -p session.participant_id:=P07 -p session.condition:=test-track -p session.session_number:=2
# "/**": any node started with this file takes these values, renamed (__node:=) or not
/**:
  ros__parameters:
    session.participant_id: ""            # required, e.g. P07
    session.participant_id_pattern: "^P\\d{2,3}$"
    session.condition: ""                 # required: on-road | test-track | generated
    session.conditions: ["on-road", "test-track", "generated"]
    session.session_number: 1
    session.planned_duration_s: 1500.0    # the paper's ~25 min ride
    session.run_id: ""                    # empty: <participant>-s<session>-<condition>-<UTC start>
    prompt.period_s: 60.0                 # a beep every minute
    prompt.window_s: 20.0                 # a rating within 20 s answers the prompt
    stop.level: 6                         # MISC >= 6 ends the run (paper)
    stop.confirm_s: 3.0                   # press the stop key twice within 3 s
    input.debounce_s: 0.25
    input.chord_s: 0.08
    clock.jump_threshold_s: 1.0
    clock.stall_threshold_s: 2.0
    output.dir: "~/road2track/misc"
    ui.mode: "auto"                       # auto | terminal | none
    beep.mode: "auto"                     # auto | sound | bell | none
    beep.command: ""
    beep.wav: ""
    run.autostart: true
    run.exit_on_end: false
    tick.rate_hz: 20.0
