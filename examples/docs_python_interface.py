# SPDX-License-Identifier: BSD-3-Clause
import numpy as np, cknn
rng = np.random.default_rng(0)
q = rng.normal(size=(1000, 4))
poses = np.hstack([rng.random((1000, 3)), q / np.linalg.norm(q, axis=1, keepdims=True)])
t = cknn.KDTree("se3", weights=(1.0, 100.0))  # se2/se3: (position, rotation) weights
ids = t.insert(poses, workers=1)              # (n, 7) rows (x, y, z, qx, qy, qz, qw) -> int64 ids
x = poses[:5]                                 # five queries, one per row
d, i = t.query(x, k=8, eps=0.0, distance_upper_bound=np.inf, workers=-1)  # (5, 8) arrays
lists = t.query_ball_point(x, r=2.0, workers=1)  # one sorted int64 array per query
n = t.erase(ids[:10])                         # how many were in the tree: 10
p = t.points(ids[:3])                         # the rows stored under those ids
print(len(t), t.dim, t.space, t.weights, n, d.shape, len(lists), p.shape)
print(repr(t))                                # KDTree(space='se3', dim=7, n=990, weights=(1.0, 100.0))
