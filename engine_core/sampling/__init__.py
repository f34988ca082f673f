"""Random numbers and warps: the p(omega) of the seed's estimator is built from these."""
