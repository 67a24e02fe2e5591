"""Exact maximum-weight matching of general graphs, compiled; imports nothing else from qsatnet.

- :mod:`~qsatnet.matching.subset_dp`: dynamic programming over vertex subsets, for components
  of up to ~10 vertices.
- :mod:`~qsatnet.matching.blossom`: Edmonds' blossom method in O(n^3) integer arithmetic on a
  dense work space, for components of up to ~1500 vertices.
- :mod:`~qsatnet.matching.fractional`: the optimal fractional matching the blossom method starts
  from (a Hungarian-method assignment on the bipartite double cover).

A graph is passed as an :data:`EdgeList` (one entry per edge), and a component of it as the
vertex ids ``verts[:nv]`` and edge ids ``edges[:ne]`` it holds; a matcher sets ``matched[p]``
for the matched edges ``p`` of the component.
"""

from collections import namedtuple

from numba import njit

EdgeList = namedtuple(
    "EdgeList",
    [
        "u",  # (n_edges,) int64 first end point of every edge (a vertex id)
        "v",  # (n_edges,) int64 second end point
        "w",  # (n_edges,) float64 weight, > 0
    ],
)

# Kernels that take a record of arrays and allocate nothing are compiled without NRT reference
# counting: with it, every call increfs and decrefs each array of the record on entry and exit
# (19 for the blossom matcher's state), which made the matcher 20-35% slower on graphs of 12-60
# vertices in an A/B run against the build that passed arrays one by one. The caller owns the
# arrays for the whole call, so no count is needed. Such a kernel must not allocate, nor call
# one that returns a new array.
no_refcount = njit(cache=True, nogil=True, _nrt=False)
