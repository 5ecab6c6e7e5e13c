"""How far apart two footprint headings are, for the perception and geometry tests."""

import numpy as np


def heading_error(a, b):
    d = (a - b) % (np.pi / 2)
    return min(d, np.pi / 2 - d)

