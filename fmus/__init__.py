"""The components we ship: each module wraps a pure core as a component."""
