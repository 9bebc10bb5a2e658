"""Plumbing shared by the environments: config overrides, seeding, rendering helpers."""

from __future__ import annotations

import dataclasses

import numpy as np


def build_config(cls, config=None, **overrides):
    """``cls(**overrides)`` (or ``config`` with overrides); ``ValueError`` on unknown keys."""
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(overrides) - names)
    if unknown:
        raise ValueError(f"unknown {cls.__name__} option(s) {unknown}; known: {sorted(names)}")
    if config is not None:
        if not isinstance(config, cls):
            raise ValueError(f"config must be a {cls.__name__}, got {type(config).__name__}")
        return dataclasses.replace(config, **overrides)
    return cls(**overrides)


def spawn_streams(seed, names):
    """Independent generators, one per source of randomness, from one seed (same seed, same
    streams; switching one source on does not move the others)."""
    streams = np.random.SeedSequence(seed).spawn(len(names))
    return dict(zip(names, (np.random.default_rng(s) for s in streams)))


def offscreen_figure(figsize=(5, 5), dpi=80):
    """A matplotlib Figure on an Agg canvas (no display, no pyplot state)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize, dpi=dpi)
    FigureCanvasAgg(fig)
    return fig


def figure_to_rgb(fig) -> np.ndarray:
    """An (H, W, 3) uint8 array of a drawn matplotlib figure."""
    fig.canvas.draw()
    return np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()
