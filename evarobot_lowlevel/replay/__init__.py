"""Bags read back as inputs: estimate from a bag, content and plausibility checks, playback timing (no rclpy)."""
