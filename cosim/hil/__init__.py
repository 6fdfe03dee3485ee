"""cosim/hil."""
