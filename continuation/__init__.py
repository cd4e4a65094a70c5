"""Generic pseudo-arclength continuation (knows nothing of bipeds)."""
