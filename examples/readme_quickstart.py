# SPDX-License-Identifier: BSD-3-Clause
import numpy as np, cknn
tree = cknn.KDTree("l2", dim=3)                     # or "so3", "se3", ...: docs/python.md
ids = tree.insert(np.random.default_rng(0).random((10000, 3)))  # int64 ids 0, 1, ...
d, i = tree.query([0.5, 0.5, 0.5], k=4)             # like scipy's cKDTree.query
print(len(tree), d, i)
