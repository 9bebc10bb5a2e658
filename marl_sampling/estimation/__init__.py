"""marl_sampling.estimation: see docs/ARCHITECTURE.md for what lives here."""
