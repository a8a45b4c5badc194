//! Plugin traits and registry; the PIP model, height surfaces and footstep planners.
