# SPDX-License-Identifier: BSD-3-Clause
import pickle
import numpy as np
from cknn import cKDTree                        # instead of: from scipy.spatial import cKDTree
rng = np.random.default_rng(0)
pts = rng.random((1000, 3))
t = cKDTree(pts, leafsize=16, boxsize=[1.0, 1.0, 0.0])  # periodic in x and y, open in z
d, i = t.query(pts[:5], k=[1, 4], p=np.inf, workers=-1)  # the 1st and 4th nearest: (5, 2)
near = t.query_ball_point(pts[:5], r=[0.1, 0.1, 0.2, 0.2, 0.3], return_length=True)
pairs = t.query_pairs(0.05, output_type="ndarray")  # (npairs, 2), i < j
counts = t.count_neighbors(t, [0.05, 0.1], weights=rng.random(1000))
m = t.sparse_distance_matrix(t, 0.05, output_type="coo_matrix")  # needs scipy
back = pickle.loads(pickle.dumps(t))
print(d.shape, near, pairs.shape, counts, m.shape, back.query(pts[0]), t.query(pts[0], k=2)[1])
