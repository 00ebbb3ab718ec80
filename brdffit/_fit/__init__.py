"""Fitting: residuals and the noise model, packed problems, least squares (optimistix), MCMC (emcee), results and the verdict."""
