#!/usr/bin/env python3
# SPDX-License-Identifier: BSD-3-Clause
# Writes the operation fuzzer's seed corpus (tests/fuzz/corpus/): for each of the 10 spaces one
# input under each policy and leaf size (libFuzzer rarely reaches a pair its seeds lack), opening
# with a bulk insert into the empty tree and then pseudo-random operations (a fixed seed: the
# output is the same on every run). Byte layout: fuzz_ops.hpp and entry.cpp. Run from anywhere.
import os
import random

SPACES = ["l1", "l2", "linf", "lp3", "l2dyn", "so2", "so3", "se2", "se3", "so3_l2"]
POLICIES = ["concurrent", "locked", "single_thread"]
out = os.path.join(os.path.dirname(os.path.abspath(__file__)), "corpus")
os.makedirs(out, exist_ok=True)
rng = random.Random(20240611)
for s, space in enumerate(SPACES):
    for p, policy in enumerate(POLICIES):
        for small in (0, 1):
            data = bytes([s, p + 3 * small])
            data += bytes([2, 40, 1]) + bytes(rng.randrange(256) for _ in range(150))  # bulk insert
            data += bytes(rng.randrange(256) for _ in range(rng.randrange(100, 400)))
            leaf = "small" if small else "default"
            with open(os.path.join(out, f"{space}_{policy}_{leaf}"), "wb") as f:
                f.write(data)
