"""Run bookkeeping: what identifies a run, skipping finished ones, resuming killed ones, and
the status files and sweep summary that say how each ended."""
