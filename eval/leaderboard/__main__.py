"""``python -m eval.leaderboard --suite NAME --policies A,B --out DIR``: the board
(``eval.leaderboard.board``)."""

import sys

from eval.leaderboard.board import main

sys.exit(main())
