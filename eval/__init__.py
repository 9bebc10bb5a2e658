"""Evaluation tools, in three rooms and a hall.

* ``eval.leaderboard``: the runner (``run``), the suites, result files, reference scores, policy
  directories, the sandbox, submissions, the board and its HTML page, episode recording, and
  the interval statistics (``stats``) that ``train/`` uses too;
* ``eval.perf``: the speed benchmarks (``python -m eval.perf NAME``) and the soak;
* ``eval.reproduce``: the dissertation's experiments, its figures and the studies behind the
  suites' settings (``fig5_7_regime``, ``first_capture``).

The hall holds what the rooms share: ``eval.metrics`` (each env's metrics), ``eval.rollout``
(one episode of a policy), ``eval.provenance`` (commit, versions, atomic strict JSON), which
import nothing of the rooms, and three commands over the rooms, ``eval.warmup``, ``eval.demo``
and ``eval.readme_tables``.
The leaderboard imports only the hall; the benchmarks and the reproductions may import the
leaderboard (its suites, policies and statistics) and ``train``, never each other; ``train``
imports the hall and the leaderboard (``tests/project/test_layout.py`` checks these rules and that
there is no import cycle).
"""
