"""The run registry: run folders, their record, the MCAP log and checkpoints."""
