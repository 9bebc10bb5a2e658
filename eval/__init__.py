"""Evaluation tools, in three rooms and a hall.

* ``eval.leaderboard``: the runner (``run``), the suites, result files, reference scores, policy
  directories, the sandbox, submissions, the board and its HTML page, episode recording, and
  the interval statistics (``stats``) that ``train/`` uses too;
* ``eval.perf``: the speed benchmarks (``python -m eval.perf NAME``) and the soak;
* ``eval.reproduce``: the dissertation's experiments, its figures and the studies behind the
  suites' settings (``fig5_7_regime``, ``first_capture``).

The hall holds what the rooms share: ``eval.metrics`` (each env's metrics), ``eval.rollout``
(one episode of a policy), ``eval.provenance`` (commit, versions, atomic strict JSON), and two
commands over the rooms, ``eval.warmup`` and ``eval.demo``. Imports point from the rooms to the
hall, never back, and no room imports another but ``eval.reproduce`` and ``eval.perf`` the
leaderboard's suites and policies (``tests/test_layout.py`` checks there is no import cycle).
"""
