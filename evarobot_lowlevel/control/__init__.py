"""Low-level control: R_r^w (eq. 7), speed limits, per-wheel PI with anti-windup (eq. 27-28)."""
