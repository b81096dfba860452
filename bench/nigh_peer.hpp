#pragma once
// SPDX-License-Identifier: BSD-3-Clause
// bench/nigh_peer.hpp -- nigh, the paper authors' own implementation of the concurrent batched
// kd-tree (KDTreeBatch<8>), as a peer of cknn on every workload. Built only where nigh's source
// is found at configure time (CKNN_BENCH_HAVE_NIGH; bench/CMakeLists.txt says where it looks).
//
// Three forms, as nigh offers them: `nigh-concurrent` (its Concurrent tree: lock-free reads,
// concurrent inserts), `nigh-locked` (its LockedNearest, a std::shared_mutex around the
// ConcurrentRead tree: exclusive inserts, shared queries) and `nigh-nothreadsafety` (one thread).
// The metrics are nigh's own and equal cknn's: L2 on R^3, acos|q1.q2| on SO(3), and on SE(3)
// |p1 - p2| + W acos|q1.q2| with W the workload's compile-time rotation weight; every answer is
// checked against brute force in cknn's metric like every other structure's. Radius queries use
// nigh's k-nearest with k = size and a maximum radius (nigh has no separate radius query).
// Thread contract: as each nigh form's (above).
#include <algorithm>  // nigh's headers use these without including them (g++ 12)
#include <atomic>
#include <cassert>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <mutex>
#include <optional>
#include <ratio>
#include <shared_mutex>
#include <utility>
#include <vector>

#include <nigh/cartesian_space.hpp>
#include <nigh/impl/locked_nearest.hpp>
#include <nigh/kdtree_batch.hpp>
#include <nigh/lp_space.hpp>
#include <nigh/scaled_space.hpp>
#include <nigh/so3_space.hpp>

#include "adapters.hpp"

namespace cknn_bench {

namespace nigh = unc::robotics::nigh;

/// nigh's metric equal to a workload's cknn space.
template <class Keys>
struct nigh_metric;
template <>
struct nigh_metric<r3_keys> {
  using type = nigh::metric::L2Space<double, 3>;
};
template <>
struct nigh_metric<so3_keys> {
  using type = nigh::metric::SO3Space<double>;
};
template <>
struct nigh_metric<se3_keys> {
  static_assert(se3_keys::rotation_weight == 100,
                "nigh's SE(3) scale is compile time: keep it in step");
  using type = nigh::metric::CartesianSpace<
      nigh::metric::L2Space<double, 3>,
      nigh::metric::ScaledSpace<nigh::metric::SO3Space<double>, std::ratio<100>>>;
};
template <>
struct nigh_metric<se3_unit_keys> {
  static_assert(se3_unit_keys::rotation_weight == 1,
                "nigh's SE(3) scale is compile time: keep it in step");
  using type = nigh::metric::CartesianSpace<nigh::metric::L2Space<double, 3>,
                                            nigh::metric::SO3Space<double>>;
};

/// Tree is a nigh structure over ids whose key function looks ids up in the workload.
template <class W, class Tree, bool ThreadSafe>
class nigh_adapter {
 public:
  static constexpr bool inserts = true;
  static constexpr bool thread_safe = ThreadSafe;
  static constexpr bool shared_queries = true;
  nigh_adapter(const W& w, std::size_t)
      : t_(typename nigh_metric<typename W::keys_type>::type{}, key_of_id<W>{&w}), w_(w) {}
  void insert(id_t i) { t_.insert(i); }
  void nearest(id_t q, std::vector<hit>& out) const {
    out.clear();
    if (const auto n = t_.nearest(w_.key(q))) out.push_back(hit{n->first, n->second});
  }
  void nearest_k(id_t q, std::size_t k, std::vector<hit>& out) const {
    query(q, k, std::numeric_limits<double>::infinity(), out);
  }
  void within(id_t q, double r, std::vector<hit>& out) const {
    query(q, std::max<std::size_t>(t_.size(), 1), r, out);
  }
  std::uint64_t lock_wait_ns() const { return 0; }
  shape_info shape() const { return {}; }  // nigh reports no shape (its depth() counts retries)

 private:
  void query(id_t q, std::size_t k, double r, std::vector<hit>& out) const {
    thread_local std::vector<std::pair<id_t, double>> buf;
    buf.clear();
    t_.nearest(buf, w_.key(q), k, r);
    out.clear();
    for (const auto& [id, d] : buf) out.push_back(hit{id, d});
  }
  Tree t_;
  const W& w_;
};

template <class W>
using nigh_tree = nigh::Nigh<id_t, typename nigh_metric<typename W::keys_type>::type, key_of_id<W>,
                             nigh::Concurrent, nigh::KDTreeBatch<8>>;
template <class W>
using nigh_concurrent = nigh_adapter<W, nigh_tree<W>, true>;
template <class W>
using nigh_locked = nigh_adapter<
    W,
    nigh::impl::LockedNearest<nigh::Nigh<id_t, typename nigh_metric<typename W::keys_type>::type,
                                         key_of_id<W>, nigh::ConcurrentRead, nigh::KDTreeBatch<8>>>,
    true>;
template <class W>
using nigh_single_thread =
    nigh_adapter<W,
                 nigh::Nigh<id_t, typename nigh_metric<typename W::keys_type>::type, key_of_id<W>,
                            nigh::NoThreadSafety, nigh::KDTreeBatch<8>>,
                 false>;

}  // namespace cknn_bench
