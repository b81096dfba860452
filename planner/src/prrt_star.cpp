// SPDX-License-Identifier: BSD-3-Clause
// PRRT* (see prrt_star.hpp; the concurrency argument is in docs/planner.md).
#include "cknn/planner/prrt_star.hpp"

#include "timing.hpp"

#include <algorithm>
#include <cmath>
#include <latch>
#include <limits>
#include <numbers>
#include <optional>
#include <random>
#include <stdexcept>
#include <thread>
#include <unordered_map>

namespace cknn::planner {

namespace {

using timing::clock_type;
using timing::ns_since;
using timing::scoped_timer;

se3_key key_of(const pose& p) { return {p.position, p.orientation}; }

/// Times one call into the nearest-neighbour structure, which adds its lock wait to `wait`: on
/// destruction, adds the time it lived less that wait to split.nn_ns, and the wait to
/// split.lock_wait_ns.
class nn_call_timer {
 public:
  explicit nn_call_timer(time_split& split) : split_(split), start_(clock_type::now()) {}
  nn_call_timer(const nn_call_timer&) = delete;
  nn_call_timer& operator=(const nn_call_timer&) = delete;
  ~nn_call_timer() { split_.nn_ns += ns_since(start_) - wait, split_.lock_wait_ns += wait; }
  std::int64_t wait = 0;

 private:
  time_split& split_;
  clock_type::time_point start_;
};

/// What is known of the motion between a candidate and the new state.
enum class edge_state {
  unchecked,
  sampled,  ///< passed the sampled check; certification (certify_mode::edges) is still to do
  valid,    ///< may be linked
  invalid,
};

/// State dimension of SE(3), for OMPL's k_rrt and r_rrt.
constexpr double se3_dimension = 6;

}  // namespace

/// A neighbour of the new state: the distance to it, the cost through it, and what is known of
/// the motion between them. The distance is the one the nearest-neighbour structure returned:
/// the planner's metric, but computed from the structure's stored keys, so it may differ from
/// edge_length in the last bits. It orders and screens the candidates; every cost a link records
/// is computed from edge_length (invariant COST and check_tree need those bits).
struct prrt_star::candidate {
  node* n;
  double d;
  double cost;
  edge_state edge;
};

/// The new state a sample extends the tree to, the tree node it is steered from, whether it is
/// the sample itself (within the range of that node), and whether the motion from that node
/// passed the sampled check (else the state is valid but must find another parent).
struct prrt_star::extension {
  pose state;
  node* nearest;
  bool reaches;
  bool from_nearest;
};

struct prrt_star::worker {
  worker(std::size_t i, sample_stream s, collision_checker::context c)
      : index(i), stream(std::move(s)), ctx(std::move(c)) {}
  std::size_t index;
  sample_stream stream;
  collision_checker::context ctx;
  // Arenas owned by this worker: only it appends; others read elements through published
  // pointers. std::deque never moves its elements, so those pointers stay valid.
  std::deque<node> nodes;
  std::deque<link> links;
  std::deque<child_entry> entries;
  std::vector<nn_neighbor> near, far;
  std::vector<candidate> candidates;
  std::vector<std::size_t> rewire;  // indices into candidates
  std::vector<node*> stack;
  link* spare_link = nullptr;  // an allocated, never-published link (from a failed CAS) to reuse
  time_split split;
  std::uint64_t rewires = 0, cost_updates = 0, neighbours = 0;
  // [samples.count] relaxed: written by this worker only, read by the monitor for progress; it
  // publishes nothing.
  alignas(64) std::atomic<std::uint64_t> samples{0};
  std::atomic<bool> done{
      false};  // [worker.done] relaxed: the monitor stops waiting early; join syncs
};

prrt_star::prrt_star(const scene& s, prrt_options options)
    : options_(std::move(options)),
      scene_(s),
      checker_(scene_, options_.weights, options_.resolution_fraction),
      space_(options_.weights.position, options_.weights.rotation) {
  if (options_.threads == 0) options_.threads = std::max(1u, std::thread::hardware_concurrency());
  if (!(options_.time_limit > 0) || !std::isfinite(options_.time_limit))
    throw std::invalid_argument("time limit must be positive and finite, got " +
                                std::to_string(options_.time_limit));
  if (!(options_.range_fraction > 0 && options_.range_fraction <= 1))
    throw std::invalid_argument("range fraction must be in (0, 1], got " +
                                std::to_string(options_.range_fraction));
  if (!(options_.goal_bias >= 0 && options_.goal_bias <= 1))
    throw std::invalid_argument("goal bias must be in [0, 1], got " +
                                std::to_string(options_.goal_bias));
  if (!(options_.rewire_factor > 0) || !std::isfinite(options_.rewire_factor))
    throw std::invalid_argument("rewire factor must be positive, got " +
                                std::to_string(options_.rewire_factor));
  if (!(options_.report_period > 0)) throw std::invalid_argument("report period must be positive");
  certify_edges_ = options_.certify == certify_mode::edges;
  nn_ = options_.make_nn ? options_.make_nn(options_.weights)
                         : make_nn_index(options_.nn, options_.weights);
  range_ = options_.range_fraction * checker_.extent();
  min_edge_ = 1e-9 * checker_.extent();
  // OMPL 1.5's RRT* constants: k_rrt = f 2^(d+1) e (1 + 1/d); r_rrt = f (2 (1 + 1/d))^(1/d)
  // (mu / zeta_d)^(1/d), with mu the measure of the space scaled by the metric weights and zeta_d
  // the unit d-ball; and Karaman and Frazzoli's k_rrg = f e (1 + 1/d) (see neighbours()).
  const double d = se3_dimension;
  k_rrt_ = options_.rewire_factor * std::pow(2.0, d + 1) * std::numbers::e * (1 + 1 / d);
  k_rrg_ = options_.rewire_factor * std::numbers::e * (1 + 1 / d);
  const Eigen::Vector3d side = scene_.bounds.sizes();
  const double mu = side.prod() * std::pow(options_.weights.position, 3) * std::numbers::pi *
                    std::numbers::pi * std::pow(options_.weights.rotation, 3);
  const double zeta = std::pow(std::numbers::pi, 3) / 6;
  r_rrt_ = options_.rewire_factor * std::pow(2 * (1 + 1 / d), 1 / d) * std::pow(mu / zeta, 1 / d);

  auto ctx = checker_.make_context();
  if (!checker_.valid(ctx, scene_.start))
    throw std::invalid_argument("the start state of scene '" + scene_.name +
                                "' is in collision or out of bounds");
  if (!checker_.valid(ctx, scene_.goal))
    throw std::invalid_argument("the goal state of scene '" + scene_.name +
                                "' is in collision or out of bounds");
  root_ = &root_arena_.emplace_back(scene_.start, false, checker_.clearance(ctx, scene_.start));
  root_->current.store(&root_links_.emplace_back(link{nullptr, 0.0}),
                       std::memory_order_relaxed);  // not shared yet
  std::int64_t wait = 0;
  nn_->insert(root_, wait);  // publishes the root (the structure's insert releases)
}

prrt_star::~prrt_star() = default;

double prrt_star::edge_length(const node* a, const node* b) const {
  return space_.distance(key_of(a->state), key_of(b->state));
}

const link* prrt_star::new_link(worker& w, const node* parent, double cost) {
  if (w.spare_link) {
    link* l = std::exchange(w.spare_link, nullptr);
    *l = link{parent, cost};  // never published: no other thread can see it
    return l;
  }
  return &w.links.emplace_back(link{parent, cost});
}

void prrt_star::push_child(worker& w, node* parent, node* child) {
  child_entry* e = &w.entries.emplace_back(child_entry{child, nullptr});
  child_entry* head = parent->children.load(std::memory_order_seq_cst);  // [children.sc]
  do e->next = head;  // e is unpublished until the CAS succeeds
  while (!parent->children.compare_exchange_weak(head, e,
                                                 std::memory_order_seq_cst,  // [children.sc]
                                                 std::memory_order_seq_cst));
}

bool prrt_star::relax_child(worker& w, const node* p, node* c) {
  const double d = edge_length(p, c);
  for (;;) {
    const link* lc = c->current.load(std::memory_order_seq_cst);  // [link.sc]
    if (lc->parent != p) return false;                            // a stale child entry
    const double pc = p->cost();
    const double nc = pc + d;
    if (!(nc < lc->cost) || !(nc > pc)) return false;  // nothing to gain (or COST would break)
    const link* nl = new_link(w, p, nc);
    if (c->current.compare_exchange_strong(lc, nl, std::memory_order_seq_cst)) {  // [link.sc]
      ++w.cost_updates;
      return true;
    }
    w.spare_link = const_cast<link*>(nl);  // lost the race: nl stays unpublished; retry
  }
}

void prrt_star::relax_subtree(worker& w, node* from) {
  w.stack.clear();
  w.stack.push_back(from);
  while (!w.stack.empty()) {
    node* y = w.stack.back();
    w.stack.pop_back();
    // [children.sc] the head load acquires every entry pushed before it (each push releases, and
    // an entry's next is written before its push).
    for (child_entry* e = y->children.load(std::memory_order_seq_cst); e; e = e->next)
      if (relax_child(w, y, e->child)) w.stack.push_back(e->child);
  }
}

bool prrt_star::try_rewire(worker& w, node* c, node* p, double d) {
  for (;;) {
    const link* lc = c->current.load(std::memory_order_seq_cst);  // [link.sc]
    const double pc = p->cost();
    const double nc = pc + d;
    if (!(nc < lc->cost) || !(nc > pc)) return false;
    const link* nl = new_link(w, p, nc);
    if (c->current.compare_exchange_strong(
            lc, nl, std::memory_order_seq_cst)) {  // [link.sc] LINEARIZES rewire
      if (lc->parent != p) push_child(w, p, c);
      // p's cost may have fallen between our read of it and the push, by a thread whose walk of
      // p's children missed c: read it again now that c is in the list (docs/planner.md, Dekker).
      relax_child(w, p, c);
      relax_subtree(w, c);
      return true;
    }
    w.spare_link = const_cast<link*>(nl);
  }
}

void prrt_star::neighbours(worker& w, const pose& x) {
  const std::size_t n = nn_->size();
  nn_call_timer timer(w.split);
  std::int64_t& wait = timer.wait;
  // Karaman and Frazzoli's count, k_rrg = 1.1 e (1 + 1/d) ln(n + 1).
  const auto k_far = static_cast<std::size_t>(std::ceil(k_rrg_ * std::log(double(n + 1))));
  // [goals.push] read relaxed: it only picks the neighbourhood's size, and any neighbourhood
  // leaves the tree exact; a null read just after the goal entered costs one small one more.
  if (options_.quick_first && goals_.load(std::memory_order_relaxed) == nullptr) {
    nn_->nearest_k(key_of(x), k_far, w.near, wait);
  } else if (options_.r_nearest) {
    const double r = std::min(
        range_, r_rrt_ * std::pow(std::log(double(n + 1)) / double(n + 1), 1 / se3_dimension));
    nn_->nearest_r(key_of(x), r, w.near, wait);
  } else {
    const auto k = static_cast<std::size_t>(std::ceil(k_rrt_ * std::log(double(n + 1))));
    // The k nearest closer than the range (OMPL 1.5's k-nearest RRT* tries only those as parents
    // and rewires), by one ranged k-nearest query, and besides them the k_rrg nearest at any
    // distance, so that a cheap edge longer than the range stays a candidate
    // (docs/reports/planner-measurements-2026-12-21.md measures both).
    nn_->nearest_k_within(key_of(x), k, range_, w.near, wait);
    while (!w.near.empty() && !(w.near.back().distance < range_)) w.near.pop_back();
    // With at least k_far nodes closer than the range, the k_far nearest are all among them
    // (k_far < k), so the second query would add nothing: it runs only when fewer lie within.
    if (w.near.size() < k_far) {
      nn_->nearest_k(key_of(x), k_far, w.far, wait);
      for (const nn_neighbor& f : w.far)
        if (!(f.distance < range_)) w.near.push_back(f);  // still sorted: these are >= range
    }
  }
  w.neighbours += w.near.size();
}

bool prrt_star::reparent(worker& w, node* c) {
  neighbours(w, c->state);
  w.candidates.clear();
  const double current = c->cost();
  for (const nn_neighbor& nb : w.near) {  // only a neighbour that is cheaper through can be chosen
    const double through = nb.value->cost() + nb.distance;
    if (nb.value != c && through < current)
      w.candidates.push_back({nb.value, nb.distance, through, edge_state::unchecked});
  }
  std::sort(w.candidates.begin(), w.candidates.end(),
            [](const candidate& a, const candidate& b) { return a.cost < b.cost; });
  for (const candidate& p : w.candidates) {
    if (!(p.cost < c->cost())) break;  // sorted: nothing cheaper follows
    if (p.n == c->parent()) continue;
    bool ok = false;
    {
      const scoped_timer collision(w.split.collision_ns);
      // Both ends are tree nodes; their clearances (where computed) clear the poses near them.
      ok = checker_.interior_valid_cleared(w.ctx, p.n->state, c->state, p.n->clearance,
                                           c->clearance);
      if (ok && certify_edges_)
        ok = checker_.motion_certified(w.ctx, p.n->state, c->state, p.n->clearance, c->clearance);
    }
    if (ok &&
        try_rewire(w, c, p.n,
                   edge_length(p.n, c))) {  // COST rules out p below c: p would cost more than c
      ++w.rewires;
      return true;
    }
  }
  return false;
}

sample_stream::sample_stream(const scene& s, double goal_bias, std::uint64_t seed,
                             std::size_t thread)
    : rng_(seed * 0x9E3779B97F4A7C15ull + thread),
      lo_(s.bounds.min()),
      side_(s.bounds.sizes()),
      goal_(s.goal),
      goal_bias_(goal_bias) {}

sample_stream::sample sample_stream::next() {
  if (unit_(rng_) < goal_bias_) return {goal_, true};
  sample x{{}, false};
  // z, y, x: one fixed order, so that a seed gives the same samples whatever the compiler (the
  // order of a constructor's arguments is unspecified).
  const double pz = unit_(rng_), py = unit_(rng_), px = unit_(rng_);
  x.state.position = lo_ + Eigen::Vector3d(px, py, pz).cwiseProduct(side_);
  // Uniform rotation (Shoemake): coefficients in Eigen's stored order (x, y, z, w).
  const double u1 = unit_(rng_), u2 = 2 * std::numbers::pi * unit_(rng_),
               u3 = 2 * std::numbers::pi * unit_(rng_);
  const double a = std::sqrt(1 - u1), b = std::sqrt(u1);
  x.state.orientation.coeffs() << a * std::sin(u2), a * std::cos(u2), b * std::sin(u3),
      b * std::cos(u3);
  x.state.orientation.normalize();
  return x;
}

void prrt_star::run_worker(worker& w) {
  const std::uint64_t quota =
      options_.max_samples ? (options_.max_samples + options_.threads - 1) / options_.threads : 0;
  while (!stop_.load(std::memory_order_relaxed)) {                                 // [stop.flag]
    const std::uint64_t done_samples = w.samples.load(std::memory_order_relaxed);  // own counter
    if (quota && done_samples >= quota) break;
    w.samples.store(done_samples + 1, std::memory_order_relaxed);  // [samples.count]
    const scoped_timer iteration(w.split.total_ns);
    ++w.split.iterations;
    iterate(w);
  }
  w.done.store(true, std::memory_order_relaxed);  // [worker.done]
}

void prrt_star::iterate(worker& w) {
  const auto [x_rand, goal_sample] = w.stream.next();
  const std::optional<extension> e = extend(w, x_rand, goal_sample);
  if (!e) return;
  neighbours(w, e->state);
  node* x = make_node(w, *e, goal_sample);
  if (!x) return;
  node* parent = choose_parent(w, x);
  if (!parent || !link_node(w, parent, x)) {
    w.nodes.pop_back();
    return;
  }
  if (x->goal) record_goal(w, x);
  // The parent's cost may have fallen since we read it (see try_rewire).
  if (relax_child(w, parent, x)) relax_subtree(w, x);
  rewire_neighbours(w, x, parent);
}

std::optional<prrt_star::extension> prrt_star::extend(worker& w, const pose& x_rand,
                                                      bool goal_sample) {
  const nn_neighbor near = [&] {
    nn_call_timer timer(w.split);
    return nn_->nearest(key_of(x_rand), timer.wait);
  }();
  node* nearest = near.value;
  if (near.distance < min_edge_) {
    // The sample is already in the tree: the goal, sampled again. OMPL's RRT* would insert it
    // once more with the cheapest parent among its neighbours; here the existing node gets
    // that parent instead, so the goal keeps up with neighbours whose costs have fallen.
    if (goal_sample) reparent(w, nearest);
    return std::nullopt;
  }
  const bool reaches = near.distance <= range_;
  const pose x_new = reaches ? x_rand : interpolate(nearest->state, x_rand, range_ / near.distance);
  bool end_valid = false, free = false;
  {
    const scoped_timer collision(w.split.collision_ns);
    end_valid = checker_.valid(w.ctx, x_new);
    free = end_valid &&
           checker_.interior_valid_cleared(w.ctx, nearest->state, x_new, nearest->clearance, 0.0);
  }
  if (!end_valid || (!free && options_.nearest_only)) return std::nullopt;
  return extension{x_new, nearest, reaches, free};
}

node* prrt_star::make_node(worker& w, const extension& e, bool goal_sample) {
  double x_clearance = 0.0;
  {
    const scoped_timer collision(w.split.collision_ns);
    if (certify_edges_) x_clearance = checker_.clearance(w.ctx, e.state);
  }
  if (certify_edges_ && x_clearance < checker_.min_clearance()) return nullptr;
  // Unpublished until linked.
  node* x = &w.nodes.emplace_back(e.state, goal_sample && e.reaches, x_clearance);
  // The motion from the nearest node passed the sampled check, or is known blocked;
  // certification (when on) is still to do.
  const edge_state known = !e.from_nearest  ? edge_state::invalid
                           : certify_edges_ ? edge_state::sampled
                                            : edge_state::valid;
  w.candidates.clear();
  bool duplicate = false, has_nearest = false;
  for (const nn_neighbor& nb : w.near) {
    duplicate = duplicate || nb.distance < min_edge_;
    has_nearest = has_nearest || nb.value == e.nearest;
    w.candidates.push_back({nb.value, nb.distance, nb.value->cost() + nb.distance,
                            nb.value == e.nearest ? known : edge_state::unchecked});
  }
  if (duplicate) {  // the state is already in the tree
    w.nodes.pop_back();
    return nullptr;
  }
  if (!has_nearest && e.from_nearest) {
    const double d = edge_length(e.nearest, x);
    w.candidates.push_back({e.nearest, d, e.nearest->cost() + d, known});
  }
  return x;
}

bool prrt_star::linkable(worker& w, candidate& c, const node* from, const node* to) {
  if (c.edge == edge_state::unchecked || c.edge == edge_state::sampled) {
    const scoped_timer collision(w.split.collision_ns);
    bool ok = c.edge == edge_state::sampled ||
              checker_.interior_valid_cleared(w.ctx, from->state, to->state, from->clearance,
                                              to->clearance);
    if (ok && certify_edges_)
      ok = checker_.motion_certified(w.ctx, from->state, to->state, from->clearance, to->clearance);
    c.edge = ok ? edge_state::valid : edge_state::invalid;
  }
  return c.edge == edge_state::valid;
}

node* prrt_star::choose_parent(worker& w, const node* x) {
  // The candidates form a min-heap on the cost through them (linear to build) and are popped
  // cheapest first until one is linkable -- without certification a nearest node whose motion
  // passed ends the search at the latest -- so only the few candidates tried pay the logarithmic
  // pop, not all of them a sort.
  const auto costlier = [](const candidate& a, const candidate& b) { return a.cost > b.cost; };
  std::make_heap(w.candidates.begin(), w.candidates.end(), costlier);
  for (auto end = w.candidates.end(); end != w.candidates.begin(); --end) {
    std::pop_heap(w.candidates.begin(), end, costlier);
    candidate& c = *(end - 1);
    if (linkable(w, c, c.n, x)) return c.n;
  }
  return nullptr;  // certification or the blocked motions rejected every candidate
}

bool prrt_star::link_node(worker& w, node* parent, node* x) {
  const double pc = parent->cost();
  const double cost = pc + edge_length(parent, x);
  if (!(cost > pc)) return false;  // an edge too short to add to the cost: COST needs a rise
  x->current.store(new_link(w, parent, cost), std::memory_order_relaxed);  // published by the push
  push_child(w, parent, x);
  nn_call_timer timer(w.split);
  nn_->insert(x, timer.wait);
  return true;
}

void prrt_star::record_goal(worker& w, node* x) {
  child_entry* e = &w.entries.emplace_back(child_entry{x, nullptr});
  child_entry* head = goals_.load(std::memory_order_acquire);  // [goals.push]
  do e->next = head;
  while (
      !goals_.compare_exchange_weak(head, e, std::memory_order_acq_rel, std::memory_order_acquire));
  std::int64_t first = first_solution_ns_.load(std::memory_order_relaxed);  // [first.solution]
  const std::int64_t now = ns_since(start_time_);
  if (first < 0 &&
      first_solution_ns_.compare_exchange_strong(first, now, std::memory_order_relaxed)) {
    std::uint64_t drawn = 0;
    for (const auto& other : workers_)
      drawn += other->samples.load(std::memory_order_relaxed);        // [samples.count]
    first_solution_samples_.store(drawn, std::memory_order_relaxed);  // [first.samples]
  }
}

void prrt_star::rewire_neighbours(worker& w, node* x, const node* parent) {
  // The neighbours that get cheaper through x, cheapest through them first (when a neighbour and
  // one of its descendants both qualify, the ancestor goes first, and the descendant is then
  // judged at its lowered cost). The screen reads the costs once: a neighbour it leaves out
  // cannot qualify later in this loop from anything this thread does, since rewiring only lowers
  // the neighbours' costs and x, whose ancestors all cost less than it, is in none of the
  // subtrees rewired under it. The few that pass are sorted, and each is tested again when its
  // turn comes (an earlier rewire may have lowered it).
  w.rewire.clear();
  const double x_cost = x->cost();
  for (std::size_t i = 0; i < w.candidates.size(); ++i) {
    const candidate& c = w.candidates[i];
    if (c.n != parent && x_cost + c.d < c.n->cost()) w.rewire.push_back(i);
  }
  std::sort(w.rewire.begin(), w.rewire.end(), [&](std::size_t a, std::size_t b) {
    return w.candidates[a].cost < w.candidates[b].cost;
  });
  for (const std::size_t i : w.rewire) {
    candidate& c = w.candidates[i];
    if (!(x->cost() + c.d < c.n->cost())) continue;
    if (linkable(w, c, x, c.n) && try_rewire(w, c.n, x, edge_length(x, c.n))) ++w.rewires;
  }
}

void prrt_star::certify_best_path(prrt_result& result) {
  worker& w = *workers_.front();  // the threads have joined: the tree is this thread's alone
  const std::uint64_t queries_before = w.ctx.distance_queries();
  // The floor each motion certified at (0: it failed), by (parent, child).
  std::map<std::pair<const node*, const node*>, double> floors;
  const auto floor_of = [&](const node* p, const node* c) {
    const auto [it, fresh] = floors.try_emplace({p, c}, 0.0);
    if (fresh) it->second = checker_.certified_floor(w.ctx, p->state, c->state);
    return it->second;
  };
  result.path_certified = false;
  // Each round either certifies the path or refutes one more motion (recorded in floors, never
  // tried again), so the rounds end; the bound only caps the work on a pathological tree.
  for (std::size_t round = 0; round < 1000; ++round) {
    result.path = best_path();
    if (result.path.empty()) break;
    const node* goal = nullptr;
    for (const child_entry* e = goals_.load(std::memory_order_acquire); e; e = e->next)
      if (!goal || e->child->cost() < goal->cost()) goal = e->child;  // best_path's node
    constexpr std::size_t none = std::numeric_limits<std::size_t>::max();
    std::size_t refuted = none;  // chain[refuted]'s motion from its parent failed
    double lowest = checker_.min_clearance();
    std::vector<node*> chain;  // goal .. root
    for (const node* n = goal; n; n = n->parent()) chain.push_back(const_cast<node*>(n));
    for (std::size_t i = chain.size() - 1; i > 0 && refuted == none; --i) {
      const double f = floor_of(chain[i], chain[i - 1]);
      if (f > 0)
        lowest = std::min(lowest, f);
      else
        refuted = i - 1;
    }
    if (refuted == none) {
      result.path_certified = true;
      result.path_floor = lowest;
      break;
    }
    ++result.path_repairs;
    // The refuted node, or else the first node after it on the way to the goal that can, gets a
    // parent outside the refuted node's subtree.
    bool repaired = false;
    for (std::size_t i = refuted + 1; i-- > 0 && !repaired;)
      repaired = reattach(w, chain[i], chain[refuted], floors);
    if (!repaired) break;
  }
  result.best_cost =
      result.path_certified ? best_goal_cost() : std::numeric_limits<double>::infinity();
  result.solved = result.path_certified;
  if (!result.solved) {  // no certified solution: none was found
    result.path.clear();
    result.first_solution_time = -1;
    result.first_solution_samples = 0;
  }
  result.distance_queries += w.ctx.distance_queries() - queries_before;
}

bool prrt_star::reattach(worker& w, node* v, const node* refuted,
                         std::map<std::pair<const node*, const node*>, double>& floors) {
  neighbours(w, v->state);
  w.candidates.clear();
  for (const nn_neighbor& nb : w.near) {
    // Not in the refuted node's subtree (v is there): the path would still pass the refuted
    // motion, and a node below v would close a cycle.
    bool below = false;
    for (const node* a = nb.value; a && !below; a = a->parent()) below = a == refuted;
    if (!below) {
      const double d = edge_length(nb.value, v);
      w.candidates.push_back({nb.value, d, nb.value->cost() + d, edge_state::unchecked});
    }
  }
  std::sort(w.candidates.begin(), w.candidates.end(),
            [](const candidate& a, const candidate& b) { return a.cost < b.cost; });
  for (const candidate& c : w.candidates) {
    const auto [it, fresh] = floors.try_emplace({c.n, v}, 0.0);
    if (fresh && checker_.interior_valid(w.ctx, c.n->state, v->state))
      it->second = checker_.certified_floor(w.ctx, c.n->state, v->state);
    if (!(it->second > 0)) continue;
    v->current.store(new_link(w, c.n, c.cost), std::memory_order_seq_cst);  // [link.sc]
    push_child(w, c.n, v);
    restate_subtree(w, v);
    return true;
  }
  return false;
}

void prrt_star::restate_subtree(worker& w, node* from) {
  w.stack.clear();
  w.stack.push_back(from);
  while (!w.stack.empty()) {
    node* y = w.stack.back();
    w.stack.pop_back();
    for (child_entry* e = y->children.load(std::memory_order_seq_cst); e; e = e->next) {
      node* c = e->child;
      if (c->parent() != y) continue;  // a stale entry
      c->current.store(new_link(w, y, y->cost() + edge_length(y, c)), std::memory_order_seq_cst);
      w.stack.push_back(c);
    }
  }
}

double prrt_star::best_goal_cost() const {
  double best = std::numeric_limits<double>::infinity();
  for (const child_entry* e = goals_.load(std::memory_order_acquire); e;
       e = e->next)  // [goals.push]
    best = std::min(best, e->child->cost());
  return best;
}

std::vector<pose> prrt_star::best_path() const {
  const node* best = nullptr;
  for (const child_entry* e = goals_.load(std::memory_order_acquire); e;
       e = e->next)  // [goals.push]
    if (!best || e->child->cost() < best->cost()) best = e->child;
  std::vector<pose> path;
  const std::size_t limit = nodes().size();
  for (const node* n = best; n && path.size() <= limit; n = n->parent()) path.push_back(n->state);
  std::reverse(path.begin(), path.end());
  return path;
}

bool prrt_star::best_path_certifies(collision_checker::context& ctx) const {
  const node* best = nullptr;
  for (const child_entry* e = goals_.load(std::memory_order_acquire); e;
       e = e->next)  // [goals.push]
    if (!best || e->child->cost() < best->cost()) best = e->child;
  // Workers may rewire meanwhile: each motion checked is an edge of the tree when it is read, and
  // the walk is bounded in case a rewire makes it revisit nodes.
  std::size_t steps = 0;
  for (const node* n = best; n;) {
    const node* p = n->parent();
    if (!p) break;
    if (++steps > (std::size_t{1} << 20) || checker_.certified_floor(ctx, p->state, n->state) <= 0)
      return false;
    n = p;
  }
  return best != nullptr;
}

prrt_result prrt_star::solve(const std::function<void(const progress&)>& on_progress) {
  if (!workers_.empty()) throw std::logic_error("cknn::planner::prrt_star::solve: called twice");
  for (std::size_t i = 0; i < options_.threads; ++i)
    workers_.push_back(std::make_unique<worker>(
        i, sample_stream{scene_, options_.goal_bias, options_.seed, i}, checker_.make_context()));

  prrt_result result;
  result.threads = options_.threads;
  auto row = [&](double elapsed) {
    std::uint64_t samples = 0;
    for (const auto& w : workers_)
      samples += w->samples.load(std::memory_order_relaxed);  // [samples.count]
    return convergence_row{elapsed, best_goal_cost(), nn_->size(), samples};
  };

  std::latch ready(static_cast<std::ptrdiff_t>(options_.threads) + 1);
  std::vector<std::jthread> threads;
  for (auto& w : workers_)
    threads.emplace_back([this, &ready, wp = w.get()] {
      ready.arrive_and_wait();
      run_worker(*wp);
    });
  start_time_ = clock_type::now();
  ready.arrive_and_wait();
  result.convergence.push_back(row(0));

  double next_row = options_.report_period, next_progress = 1.0;
  // stop_on_solution with certify_mode::path: the best cost whose path was last found not to
  // certify, so that each new best path is checked once.
  auto monitor_ctx = checker_.make_context();
  double refuted_cost = -1;
  const auto may_stop = [&] {
    if (options_.certify != certify_mode::path) return true;
    const double cost = best_goal_cost();
    if (cost == refuted_cost) return false;
    if (best_path_certifies(monitor_ctx)) return true;
    refuted_cost = cost;
    return false;
  };
  for (;;) {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
    const double elapsed = double(ns_since(start_time_)) * 1e-9;
    bool all_done = true;
    for (const auto& w : workers_)
      all_done = all_done && w->done.load(std::memory_order_relaxed);  // [worker.done]
    const bool solved =
        first_solution_ns_.load(std::memory_order_relaxed) >= 0;  // [first.solution]
    if (elapsed >= options_.time_limit || all_done ||
        (options_.stop_on_solution && solved && may_stop()))
      break;
    if (elapsed >= next_row) {
      result.convergence.push_back(row(elapsed));
      next_row += options_.report_period;
    }
    if (on_progress && elapsed >= next_progress) {
      const convergence_row& r = result.convergence.back();
      on_progress(progress{elapsed, r.samples, r.tree_size, r.best_cost});
      next_progress += 1.0;
    }
  }
  stop_.store(true, std::memory_order_relaxed);  // [stop.flag]
  threads.clear();                               // joins: every worker's writes are visible now
  result.elapsed = double(ns_since(start_time_)) * 1e-9;
  result.convergence.push_back(row(result.elapsed));

  for (const auto& w : workers_) {
    result.split.nn_ns += w->split.nn_ns;
    result.split.lock_wait_ns += w->split.lock_wait_ns;
    result.split.collision_ns += w->split.collision_ns;
    result.split.total_ns += w->split.total_ns;
    result.split.iterations += w->split.iterations;
    result.samples += w->samples.load(std::memory_order_relaxed);
    result.nodes += w->nodes.size();
    result.rewires += w->rewires;
    result.neighbours += w->neighbours;
    result.cost_updates += w->cost_updates;
    result.state_checks += w->ctx.state_checks();
    result.distance_queries += w->ctx.distance_queries();
    result.cleared_poses += w->ctx.cleared_poses();
  }
  result.nodes += 1;  // the root
  result.distance_queries += monitor_ctx.distance_queries();
  result.best_cost = best_goal_cost();
  result.solved = std::isfinite(result.best_cost);
  const std::int64_t first =
      first_solution_ns_.load(std::memory_order_relaxed);  // [first.solution]
  result.first_solution_time = first < 0 ? -1.0 : double(first) * 1e-9;
  result.first_solution_samples =
      first_solution_samples_.load(std::memory_order_relaxed);  // [first.samples]
  if (result.solved) result.path = best_path();
  if (result.solved && options_.certify == certify_mode::edges) {
    result.path_certified = true;  // every linked edge was
    result.path_floor = checker_.min_clearance();
  }
  if (result.solved && options_.certify == certify_mode::path) {
    certify_best_path(result);
    result.convergence.back().best_cost = result.best_cost;  // the end's row: the certified cost
  }
  return result;
}

std::vector<const node*> prrt_star::nodes() const {
  std::vector<const node*> out{root_};
  for (const auto& w : workers_)
    for (const node& n : w->nodes) out.push_back(&n);
  return out;
}

std::string prrt_star::check_tree() const {
  const std::vector<const node*> all = nodes();
  std::unordered_map<const node*, double> chain;  // cost summed from the root
  chain[root_] = 0.0;
  std::vector<const node*> up;
  for (const node* n : all) {
    const link* l = n->current.load(std::memory_order_seq_cst);  // [link.sc]
    if (n != root_) {
      if (!l->parent) return "a node other than the root has no parent";
      const double expected = l->parent->cost() + edge_length(l->parent, n);
      if (l->cost != expected)
        return "a node's cost " + std::to_string(l->cost) +
               " differs from its parent's cost + edge " + std::to_string(expected);
    } else if (l->parent || l->cost != 0) {
      return "the root has a parent or a non-zero cost";
    }
    // Walk up to a node whose chain cost is known; more than all.size() steps means a cycle.
    up.clear();
    const node* a = n;
    while (!chain.count(a)) {
      if (!a) return "a parent chain ends without reaching the root";
      up.push_back(a);
      if (up.size() > all.size()) return "the parent pointers form a cycle";
      a = a->parent();
    }
    double c = chain[a];
    for (auto it = up.rbegin(); it != up.rend(); ++it) {
      c = c + edge_length((*it)->parent(), *it);
      chain[*it] = c;
    }
    if (chain[n] != n->cost())
      return "a node's cost " + std::to_string(n->cost()) +
             " differs from the cost along its chain " + std::to_string(chain[n]);
  }
  return {};
}

}  // namespace cknn::planner
