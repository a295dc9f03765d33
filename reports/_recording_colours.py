"""Colours of the recordings, as 0-255 RGB: one per engine (the PNG plots' colours), shades of it
per articulation angle, and one per loading of a sweep (a sequential map, so that neighbouring
loadings have neighbouring colours)."""

from __future__ import annotations


def engine_rgb(name: str) -> tuple[int, int, int]:
    """An engine's colour in the plots (grey for an unknown engine)."""
    from matplotlib.colors import to_rgb

    from ._plots import ENGINE_COLOURS

    return tuple(int(round(255 * c)) for c in to_rgb(ENGINE_COLOURS.get(name, "0.8")))


def shade(rgb, index: int) -> tuple[int, int, int]:
    """``rgb`` lightened for the ``index``-th articulation angle (0: unchanged), so that phi_1,
    phi_2, ... of one engine read as one family."""
    mix = min(0.6, 0.3 * index)
    return tuple(int(round(c + (255 - c) * mix)) for c in rgb)


def loading_rgb(k: int, n: int) -> tuple[int, int, int]:
    """The colour of loading ``k`` of ``n`` (viridis-like from dark blue to yellow; a single
    loading is red, the colour the bifurcation view uses for AUTO-07p)."""
    if n <= 1:
        return (214, 39, 40)
    from matplotlib import colormaps

    r, g, b, _ = colormaps["plasma"](0.1 + 0.8 * k / (n - 1))
    return (int(round(255 * r)), int(round(255 * g)), int(round(255 * b)))


def lighter(rgb, mix: float = 0.55) -> tuple[int, int, int]:
    """``rgb`` mixed with white (``mix`` 0: unchanged, 1: white): the unstable part of a branch."""
    return tuple(int(round(c + (255 - c) * mix)) for c in rgb)
