"""Monte Carlo campaigns: dispersion files (:mod:`.dispersion`) and seeded sweeps of a mission."""
