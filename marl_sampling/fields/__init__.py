"""marl_sampling.fields: see DESIGN.md for what lives here."""
