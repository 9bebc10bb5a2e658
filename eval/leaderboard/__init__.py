"""The leaderboard: suites of scenarios, the runner, result files, reference scores, policy
directories, the sandbox, submissions, the board (``python -m eval.leaderboard``), its HTML
page, episode recording and the interval statistics (``eval.leaderboard.stats``)."""
