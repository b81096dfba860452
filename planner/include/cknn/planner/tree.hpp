#pragma once
// SPDX-License-Identifier: BSD-3-Clause
// cknn/planner/tree.hpp -- the nodes of PRRT*'s shared motion tree and their lock-free links.
//
// A node's parent and cost change together: they live in an immutable `link` record, and a node
// points at its current link through one atomic pointer, so that "parent p with cost c" is replaced
// by a single compare-and-swap. Links are never freed or reused while the planner lives, so a CAS
// that succeeds proves that nobody changed the pair since it was read (no ABA). Every node also
// heads a push-only list of child entries; an entry for c in p's list means that c had parent p at
// some time -- it is current only while c's link still names p (stale entries are skipped).
//
// Invariant (COST): for every node c with link {p, C}, C > cost(p) and C >= cost(p) + d(p, c),
// where cost(p) is p's current link cost. It holds because links are only ever replaced by links of
// strictly lower cost, and a new link's cost is computed from a cost of p read before the CAS (p's
// cost can only have fallen since). Costs therefore strictly fall along every parent chain, so the
// parent pointers never form a cycle, at any instant.
//
// Thread contract: `state`, `goal` and `clearance` are immutable once the node is published; `link`
// and `children` are the atomics described at their declarations. Nodes live in per-thread arenas
// of the planner and are freed with it.
#include <Eigen/Geometry>
#include <atomic>
#include <tuple>

#include "cknn/planner/scene.hpp"

namespace cknn::planner {

struct node;

/// A parent and the cost through it; immutable once published.
struct link {
  const node* parent;  ///< null for the root
  double cost;         ///< cost-to-come from the root along parent
};

/// One entry of a node's child list; both fields are immutable once the entry is published.
struct child_entry {
  node* child;
  child_entry* next;
};

using se3_key = std::tuple<Eigen::Vector3d, Eigen::Quaterniond>;

struct node {
  node(const pose& s, bool is_goal, double c = 0) : state(s), goal(is_goal), clearance(c) {}

  pose state;        ///< immutable
  bool goal;         ///< immutable: the state is the goal state
  double clearance;  ///< immutable: a lower bound on the distance to the environment (0 when not
                     ///< computed)

  // [link.sc] seq_cst loads, stores and CASes: the current link. A CAS replaces it only by a link
  // of strictly lower cost (invariant COST). seq_cst, not acq_rel, because the
  // quiescent-consistency argument (docs/planner.md) is Dekker-shaped: a thread that links c under
  // p and then reads p's cost, and a thread that lowers p's cost and then reads p's child list,
  // must not both miss the other's write; only a single total order over [link.sc] and
  // [children.sc] rules that out. The CAS also publishes (release) the new link record's fields;
  // loads acquire them.
  std::atomic<const link*> current{nullptr};
  // [children.sc] seq_cst push (CAS on the head) and seq_cst head loads: a push-only list of the
  // nodes that have had this node as parent. The push publishes the entry's fields (release).
  std::atomic<child_entry*> children{nullptr};

  double cost() const noexcept {
    return current.load(std::memory_order_seq_cst)->cost;
  }  // [link.sc]
  const node* parent() const noexcept {
    return current.load(std::memory_order_seq_cst)->parent;
  }  // [link.sc]
};

/// The cknn key of a node: its position and orientation.
struct node_key {
  se3_key operator()(const node* n) const { return {n->state.position, n->state.orientation}; }
};

}  // namespace cknn::planner
