"""marl_sampling.fields: see docs/ARCHITECTURE.md for what lives here."""
