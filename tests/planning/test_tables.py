"""planning.tables: the padded lookup tables of passages and the localization field."""
import numpy as np

from planning.tables import padded


def test_padded_rings_the_grid_with_the_fill_and_keeps_dtype():
    grid = np.arange(6, dtype=np.int16).reshape(2, 3)
    out = padded(grid, 2, -1)
    assert out.shape == (6, 7) and out.dtype == np.int16 and out.flags.c_contiguous
    assert np.array_equal(out[2:4, 2:5], grid)
    ring = np.ones(out.shape, bool)
    ring[2:4, 2:5] = False
    assert (out[ring] == -1).all()
    occ = padded(np.zeros((3, 4), bool), 1, True)
    assert occ[0].all() and occ[-1].all() and occ[:, 0].all() and occ[:, -1].all() and not occ[1:-1, 1:-1].any()
