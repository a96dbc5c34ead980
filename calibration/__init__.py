"""Amplitude design, servo and CAN calibration, feedback-gain tuning."""
