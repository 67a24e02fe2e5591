"""Search: the design space, the objective, optimisers and baselines."""
