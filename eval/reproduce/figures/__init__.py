"""Figures of the dissertation, reproduced: ``python -m eval.reproduce.figures NAME [NAME ...]
 [--out DIR]``.

Each figure is a function ``fig(out_dir: pathlib.Path) -> dict`` in a module of this package. It
writes ``out_dir / f"{name}.png"`` and returns the figures of merit it printed (numbers a test or
a reader can check). ``FIGURES`` maps a name to ``"module:function"`` so that listing the figures
imports nothing heavy.
"""

from __future__ import annotations

import importlib

FIGURES = {
    "fig2_1": "eval.reproduce.figures.airwake:fig2_1",
    "fig2_2": "eval.reproduce.figures.downwash:fig2_2",
    "fig2_3": "eval.reproduce.figures.estimation:fig2_3",
    "fig3_4": "eval.reproduce.figures.flight:fig3_4",
    "fig3_5": "eval.reproduce.figures.flight:fig3_5",
    "fig3_6": "eval.reproduce.figures.flight:fig3_6",
    "fig3_8": "eval.reproduce.figures.pitch:fig3_8",
    "fig3_10": "eval.reproduce.figures.flight:fig3_10",
    "fig4_4": "eval.reproduce.figures.detection:fig4_4",
    "fig5_3": "eval.reproduce.figures.coverage:fig5_3",
    "fig5_4": "eval.reproduce.figures.coverage:fig5_4",
    "fig5_6": "eval.reproduce.figures.coverage:fig5_6",
    "fig5_7": "eval.reproduce.figures.coverage:fig5_7",
    "fig5_11": "eval.reproduce.figures.coverage:fig5_11",
    "training": "eval.reproduce.figures.training:training",
}


def get(name: str):
    """The figure function registered as ``name``."""
    if name not in FIGURES:
        raise ValueError(f"unknown figure {name!r}; known: {', '.join(sorted(FIGURES))}")
    module, func = FIGURES[name].split(":")
    return getattr(importlib.import_module(module), func)
