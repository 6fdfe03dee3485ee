"""cosim/scenario."""
