"""Learning mode: fit, the run loop, restarts and finalists, schedules, stop rules, optimizers,
training state and result. May import: hprnnpb.nn, .data, .inference, .evaluation, .paper,
hpcommon."""
