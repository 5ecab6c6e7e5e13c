"""Hand-built segment boxes, for the relation and predicate tests."""

import numpy as np

from tamp.relations import SegmentBoxes


def boxes(*specs, footprints=None):
    """specs: (center, size) pairs, axis aligned in the view frame."""
    c = np.array([s[0] for s in specs], float)
    h = np.array([s[1] for s in specs], float) / 2
    fps = footprints or tuple(
        np.array([[cc[0] - hh[0], cc[1] - hh[1]], [cc[0] + hh[0], cc[1] - hh[1]], [cc[0] + hh[0], cc[1] + hh[1]], [cc[0] - hh[0], cc[1] + hh[1]]])
        for cc, hh in zip(c, h)
    )
    return SegmentBoxes(lo=c - h, hi=c + h, footprints=fps, min_horizontal_extent=2 * np.minimum(h[:, 0], h[:, 1]), centers_world=c)

