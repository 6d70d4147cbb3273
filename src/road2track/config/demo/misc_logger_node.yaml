# MISC logger in the demo: no terminal UI, no beep; a prompt every minute (the paper's).
# The session (participant, planned duration, output folder) is set per run.
/**:
  ros__parameters:
    session.condition: test-track
    session.session_number: 1
    prompt.period_s: 60.0
    prompt.window_s: 20.0
    ui.mode: none
    beep.mode: none
    run.autostart: true
