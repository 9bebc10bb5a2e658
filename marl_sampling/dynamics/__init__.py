"""marl_sampling.dynamics: see DESIGN.md for what lives here."""
