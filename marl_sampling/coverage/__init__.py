"""marl_sampling.coverage: the coverage toolkit of chapter 5 (see docs/ARCHITECTURE.md).

* ``transform``: the coupled lattice transform (5.5)–(5.14), the decoupled analytic transform
  (5.19)–(5.21), the inverse lookup, Theorem 5.3.1's checks;
* ``stc``: Spanning Tree Coverage on a mask or a polygon (Fig. 5.4);
* ``path``: a closed path, its (l, theta) coordinates with the continuity rule of 5.4 and the
  R-domain control (5.25)–(5.26);
* ``formation``: sampling speed (5.1), Theorem 5.2.1, splay (5.2)–(5.3), lag splay (5.31) and
  the spirograph (5.32)–(5.33), order parameters (5.38)–(5.39).

Arrays in, arrays out: nothing here knows of environments (``baselines.stc_splay`` and
``baselines.explore_exploit`` compose these parts for ``gp_coverage_v0``).
"""
