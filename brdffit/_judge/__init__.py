"""Judging, above solving (brdffit._fit): whether a fit describes the data, statistically and visually; which
error bars are stated and the refits that make them; the basins; and the fits that users call, which solve and
then judge (fit, fit_many, fit_mcmc)."""
