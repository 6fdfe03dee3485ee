"""cosim/analysis."""
