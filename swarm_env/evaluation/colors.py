"""One colour per method across every figure of the project.

Every plot that shows methods (the Fig. 13 comparison, the evaluation plots, the MARL
benchmark's scores and curves, training curves) takes its colours from :func:`color_of`,
so a method looks the same in every figure. A name without an entry (a new method) gets a
stable colour from a spare palette.
"""

from __future__ import annotations

import zlib

METHOD_COLORS: dict[str, str] = {
    # the paper's controller and the planners of Fig. 13
    "ccc": "#1f77b4",
    "distributed-ccc": "#6baed6",
    "local-scripted": "#fd8d3c",
    "whole-formation": "#393b79",
    "pso": "#637939",
    "rrt": "#8c6d31",
    "collocation": "#843c39",
    # baselines
    "no-repair": "#7f7f7f",
    "random": "#c7c7c7",
    "scripted": "#8c564b",
    "shift-scripted": "#17becf",
    "guidance": "#bcbd22",
    # learned policies
    "sb3": "#e377c2",
    "mappo": "#ff7f0e",
    "ippo": "#2ca02c",
    "masac": "#9467bd",
    "gnn": "#d62728",
}
"""Method name -> colour (hex)."""
_SPARE = ("#ad494a", "#a55194", "#ce6dbd", "#de9ed6", "#e7ba52", "#b5cf6b", "#9c9ede")


def color_of(method: str) -> str:
    """The colour of ``method`` (:data:`METHOD_COLORS`; a stable spare one otherwise)."""
    if method in METHOD_COLORS:
        return METHOD_COLORS[method]
    return _SPARE[zlib.crc32(method.encode()) % len(_SPARE)]


__all__ = ["METHOD_COLORS", "color_of"]
