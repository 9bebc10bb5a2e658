"""marl_sampling.coverage: see DESIGN.md for what lives here."""
