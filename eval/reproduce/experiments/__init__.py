"""The dissertation's experiments: the runs behind its figures, as functions that return
trajectories and figures of merit.

They sit above the library (they compose ``marl_sampling``'s dynamics, controllers and
estimators as an env does, but are not envs) and below ``eval/reproduce/figures``, which plots
them, and ``tests``, which compare their merits with the text's figures. Each experiment is split
into a reference (what the vehicle is asked to fly), a simulation loop and its merits.

* ``eval.reproduce.experiments.flight``: chapter 3's flight experiments, Figs. 3.4
  (``waypoint_hold_in_wind``), 3.5 (``ship_landing``), 3.6 (``proximity_flight``) and 3.10
  (``downwash_avoidance``).
* ``eval.reproduce.experiments.pitch``: the pitch stand of 3.2, Fig. 3.8 (``open_loop_settling``,
  ``closed_loop_tracking``).
* ``eval.reproduce.experiments.wind_estimation``: Fig. 2.3 (``fig2_3_experiment``).

"Scenario" in this project means an entry of an ``eval/leaderboard/suites`` file (an env, a config
and a seed set); these are *experiments*.
"""
