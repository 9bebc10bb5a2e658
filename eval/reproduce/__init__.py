"""The dissertation reproduced: its experiments (``eval.reproduce.experiments``), its figures
(``python -m eval.reproduce.figures``), and the studies behind the suites' settings: the regime
of Fig. 5.7 (``eval.reproduce.fig5_7_regime``) and the first captures of Fig. 4.4
(``eval.reproduce.first_capture``)."""
