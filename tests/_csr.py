"""A CSR graph with free slots past its entries, as the compiled loops' graph buffers have."""

import numpy as np


def with_room(csr, room):
    """``csr = (indptr, indices, weights)`` with ``room`` free slots past its entries (NaN
    weights there, so a kernel that read them would show it)."""
    indptr, indices, weights = csr
    return (
        indptr,
        np.concatenate([indices, np.zeros(room, np.int64)]),
        np.concatenate([weights, np.full(room, np.nan)]),
    )
