"""marl_sampling.control: see DESIGN.md for what lives here."""
