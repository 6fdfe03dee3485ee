"""human_models."""
