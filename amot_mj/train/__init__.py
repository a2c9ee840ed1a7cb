"""Training: run folders, atomic checkpoints and resume, executor and coordinator phases."""
