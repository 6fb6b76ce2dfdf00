"""Analysis on the model: derivatives, ground reactions, equilibrium, linearization."""
