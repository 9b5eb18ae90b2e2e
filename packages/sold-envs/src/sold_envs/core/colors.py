"""The 16-colour palette of the SOLD tasks and each colour's CIEDE2000 distance to pure red.

Palette and ΔE00 values: envs.md §2.2 (the reference suite's palette, 8-bit sRGB). The distances are
stored as constants so that making an env needs no colour maths; ``compute_delta_e_to_red`` recomputes
them with colour-science (decision E4) and a test checks that both agree.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np


class Color(NamedTuple):
    name: str
    rgb255: tuple[int, int, int]


PALETTE: tuple[Color, ...] = (
    Color("lime", (0, 255, 0)),
    Color("darkslategray", (47, 79, 79)),
    Color("saddlebrown", (139, 69, 19)),
    Color("midnightblue", (25, 25, 112)),
    Color("darkgreen", (0, 100, 0)),
    Color("darkkhaki", (189, 183, 107)),
    Color("mediumturquoise", (72, 209, 204)),
    Color("red", (255, 0, 0)),
    Color("orange", (255, 165, 0)),
    Color("yellow", (255, 255, 0)),
    Color("mediumvioletred", (199, 21, 133)),
    Color("mediumblue", (0, 0, 205)),
    Color("mediumspringgreen", (0, 250, 154)),
    Color("thistle", (216, 191, 216)),
    Color("magenta", (255, 0, 255)),
    Color("dodgerblue", (30, 144, 255)),
)
NUM_COLORS = len(PALETTE)
RED = 7  # palette index of pure red, the Specific tasks' target colour
NON_RED = tuple(i for i in range(NUM_COLORS) if i != RED)

# (16, 3) float64 in [0, 1], the values written into MuJoCo rgba.
PALETTE_RGB = np.array([c.rgb255 for c in PALETTE], dtype=np.float64) / 255.0
PALETTE_RGB.setflags(write=False)

# CIEDE2000 distance of each palette colour to (255, 0, 0): sRGB -> XYZ -> CIE Lab (D65, 2° observer,
# L on 0..100), colour-science 0.4.7 (envs.md §2.2, decision E4).
DELTA_E_TO_RED = np.array(
    [
        86.6143, 48.6807, 23.0131, 53.5995, 70.0158, 47.0821, 64.0197, 0.0,
        33.7557, 64.3065, 33.3997, 54.0464, 82.8668, 39.6267, 42.5896, 52.0368,
    ]
)  # fmt: skip
DELTA_E_TO_RED.setflags(write=False)


def compute_delta_e_to_red(rgb: np.ndarray) -> np.ndarray:
    """CIEDE2000 distance of sRGB colours ``rgb`` ((..., 3) in [0, 1]) to pure red, with colour-science.

    Lab is on the 0-100 scale under D65; feeding colour's "scale 1" Lab to ``delta_E`` would give
    distances a hundred times too small (envs.md §2.2).
    """
    import colour  # imported lazily: slow, and only needed to recompute or extend the table

    rgb = np.asarray(rgb, dtype=np.float64)
    with colour.domain_range_scale("reference"):
        lab = colour.XYZ_to_Lab(colour.sRGB_to_XYZ(rgb))
        lab_red = colour.XYZ_to_Lab(colour.sRGB_to_XYZ(np.array([1.0, 0.0, 0.0])))
        return np.asarray(colour.delta_E(lab, lab_red, method="CIE 2000"), dtype=np.float64)
