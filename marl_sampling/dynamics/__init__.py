"""marl_sampling.dynamics: see docs/ARCHITECTURE.md for what lives here."""
