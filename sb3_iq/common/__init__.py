"""Shared machinery: atomic file writes, checkpoints, the demo-aware off-policy base."""
