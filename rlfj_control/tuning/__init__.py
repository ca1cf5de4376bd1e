"""Gain tuning with the batch simulator: ``tune`` (rlfj_control.tuning.tune)."""
