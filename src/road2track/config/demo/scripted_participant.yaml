# The scripted participant answering the MISC prompts from the running MSDV.
/**:
  ros__parameters:
    participant.profile: medium
    participant.seed: 1
