"""cosim/sweep."""
