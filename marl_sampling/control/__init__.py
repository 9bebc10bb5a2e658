"""marl_sampling.control: see docs/ARCHITECTURE.md for what lives here."""
