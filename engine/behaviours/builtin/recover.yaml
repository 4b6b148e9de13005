# Bring the cell to its safe state from whatever an interruption left (`cell recover`):
# nothing latched, tools in their slots, everything braked, the top plates at a pose of the
# installed layout, the rail at a station, the arm at rest (engine/programs/recovery.py).
behaviour: recover
description: Bring the cell back to its safe state after an interruption.
outcomes: [finished, failed]
states:
  recover:
    type: recover
    transitions: {done: finished, failed: failed}
