"""Compact multi-agent baselines on MultiCameraEnv (CleanRL-style single-purpose files)."""
