"""cosim/master."""
