"""cosim/fmi."""
