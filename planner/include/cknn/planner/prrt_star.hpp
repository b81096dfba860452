#pragma once
// SPDX-License-Identifier: BSD-3-Clause
// cknn/planner/prrt_star.hpp -- PRRT*, the parallel RRT* of the paper's evaluation.
//
// T threads share one motion tree and one nearest-neighbour structure (nn_index.hpp). Each
// thread repeats one iteration:
//   1. sample: a uniform position in the bounds and a uniform rotation; the goal with
//      probability goal_bias;
//   2. extend: find the nearest node and steer towards the sample by at most `range`; a new
//      state whose motion from the nearest node is blocked is kept when it is valid itself, with
//      the nearest node ruled out as its parent (unless nearest_only);
//   3. neighbours: the k nearest closer than `range`, k = ceil(k_rrt ln(n + 1)) with OMPL 1.5's
//      k_rrt = 1.1 * 2^(d+1) e (1 + 1/d), d = 6, and the ceil(1.1 e (1 + 1/d) ln(n + 1)) nearest
//      at any distance (or the r-nearest ball);
//   4. choose parent: the cheapest neighbour whose motion is valid (sampled at the resolution,
//      and with certify_mode::edges certified continuous by conservative advancement);
//   5. link the new node and insert it into the structure;
//   6. rewire: the neighbours that get cheaper through the new node.
// Parents and costs change by CAS on immutable link records (tree.hpp), so the tree never has a
// cycle; a cost decrease is pushed down the subtree by whoever made it, so that once the run is
// quiescent every node's cost equals the cost summed along its parent chain. Goal nodes are
// nodes whose state is exactly the goal, as with OMPL's GoalState; a goal sample that finds the
// goal already in the tree gives it the cheapest valid parent among its neighbours.
// Thread contract: one solve() at a time; the inspection functions are for after solve() returns.
//
//   cknn::planner::prrt_options opt;  opt.threads = 4;  opt.time_limit = 30;
//   cknn::planner::prrt_star planner{cknn::planner::builtin_scene(), opt};
//   cknn::planner::prrt_result r = planner.solve();
#include <atomic>
#include <chrono>
#include <cknn/cartesian.hpp>
#include <cstddef>
#include <cstdint>
#include <deque>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <random>
#include <string>
#include <utility>
#include <vector>

#include "cknn/planner/collision.hpp"
#include "cknn/planner/nn_index.hpp"
#include "cknn/planner/scene.hpp"
#include "cknn/planner/tree.hpp"

namespace cknn::planner {

/// What is certified continuous (collision_checker's conservative advancement) besides the
/// sampled check: nothing (OMPL's semantics, where a contact between two samples can go unseen),
/// the returned path's motions (after planning, at the lowest floor each motion needs), or every
/// edge the planner links (at the checker's fixed floor, which rejects the near-contact motions
/// that narrow passages need).
enum class certify_mode { none, path, edges };

struct prrt_options {
  std::size_t threads = 0;        ///< 0: all hardware threads
  double time_limit = 10;         ///< seconds of planning
  std::uint64_t max_samples = 0;  ///< stop after this many samples in all (0: no limit)
  std::uint64_t seed = 1;
  std::string nn = "cknn";  ///< see nn_index_names(); only a label when make_nn is set
  /// Makes the nearest-neighbour structure instead of make_nn_index(nn) when set (a structure
  /// from outside the library, e.g. through direct_index in nn_direct.hpp).
  std::function<std::unique_ptr<nn_index>(metric_weights)> make_nn;
  metric_weights weights{1.0, 100.0};
  double range_fraction = 0.2;        ///< steering range as a fraction of the metric's extent
  double resolution_fraction = 0.01;  ///< motion-check step as a fraction of the metric's extent
  double goal_bias = 0.05;
  double rewire_factor = 1.1;  ///< OMPL's default
  bool r_nearest = false;      ///< r-nearest ball instead of k-nearest
  /// Until the goal is in the tree, choose parents and rewire among the k_rrg ln(n + 1) nearest
  /// (Karaman and Frazzoli's count, as in MPT's PRRT*) instead of OMPL's k_rrt ln(n + 1) within
  /// the range. The tree gets the same nodes (at one thread, sample for sample: a node's state
  /// depends only on its nearest node), each costs less before the first solution, so that
  /// solution comes sooner in time; the costs after it are a little higher
  /// (docs/reports/planner-measurements-2026-12-21.md). Takes precedence over r_nearest until then.
  bool quick_first = false;
  certify_mode certify = certify_mode::path;
  /// Drop a sample whose motion from the nearest node is blocked, as OMPL's RRT* does, instead of
  /// trying the new state's other neighbours as parents (for the paired comparison with OMPL).
  bool nearest_only = false;
  double report_period = 0.1;     ///< seconds between convergence rows
  bool stop_on_solution = false;  ///< stop at the first solution (within about 10 ms)
};

/// PRRT*'s sample sequence. Each next() draws one uniform number in [0, 1) for the goal test and,
/// unless that number is below goal_bias (then the sample is the scene's goal), three for a
/// uniform position in the scene's bounds and three for a uniform rotation (Shoemake's method), in
/// that order, from std::mt19937_64. Worker `thread` of a planner seeded `seed` draws the stream
/// (seed, thread); another planner fed the same stream draws the same samples
/// (cknn-plan-ompl --cknn-samples).
class sample_stream {
 public:
  struct sample {
    pose state;
    bool goal;  ///< state is the scene's goal, drawn by the goal test
  };
  sample_stream(const scene& s, double goal_bias, std::uint64_t seed, std::size_t thread);
  sample next();

 private:
  std::mt19937_64 rng_;
  std::uniform_real_distribution<double> unit_{0.0, 1.0};
  Eigen::Vector3d lo_, side_;
  pose goal_;
  double goal_bias_;
};

/// Totals over all threads, in nanoseconds; iterations counts samples drawn.
struct time_split {
  std::int64_t nn_ns = 0;         ///< nearest, k/r-nearest and insert, lock waiting excluded
  std::int64_t lock_wait_ns = 0;  ///< waiting for the nearest-neighbour structure's lock
  std::int64_t collision_ns = 0;  ///< state and motion checks
  std::int64_t total_ns = 0;      ///< whole iterations
  std::uint64_t iterations = 0;
};

struct convergence_row {
  double time;       ///< seconds since the threads started
  double best_cost;  ///< infinity before the first solution
  std::size_t tree_size;
  std::uint64_t samples;
};

/// Passed to the progress callback about once a second.
struct progress {
  double elapsed;
  std::uint64_t samples;
  std::size_t tree_size;
  double best_cost;
};

struct prrt_result {
  bool solved = false;
  double best_cost;                 ///< infinity when unsolved
  double first_solution_time = -1;  ///< seconds; -1 when unsolved
  std::uint64_t first_solution_samples =
      0;                   ///< samples drawn (all threads) by then; 0 when unsolved
  double elapsed = 0;      ///< seconds the threads ran
  std::vector<pose> path;  ///< start .. goal; empty when unsolved
  /// Every motion of path is certified continuous (certify_mode path or edges); false when one
  /// could not be (a contact the sampled check missed), or with certify_mode::none.
  bool path_certified = false;
  /// The lowest clearance floor a motion of path was certified at (0 when not certified).
  double path_floor = 0;
  /// certify_mode::path: nodes of the best path given another parent after planning, because
  /// the motion from their parent failed certification. When no certified path results, the run
  /// is unsolved (solved false, no first solution); the convergence rows before the last are the
  /// planner's costs, before certification.
  std::uint64_t path_repairs = 0;
  std::vector<convergence_row> convergence;
  time_split split;
  std::uint64_t samples = 0, nodes = 0, rewires = 0, cost_updates = 0, state_checks = 0,
                distance_queries = 0;
  std::uint64_t cleared_poses =
      0;  ///< motion-check poses cleared by the ends' known clearances, unchecked
  std::uint64_t neighbours = 0;  ///< neighbourhood sizes summed over every neighbourhood searched
  std::size_t threads = 0;
};

class prrt_star {
 public:
  /// Throws: std::invalid_argument for bad options (unknown structure, non-positive time, range or
  /// weights) or a start state that is in collision or out of bounds.
  prrt_star(const scene& s, prrt_options options);
  ~prrt_star();
  prrt_star(const prrt_star&) = delete;
  prrt_star& operator=(const prrt_star&) = delete;

  /// Plans for options.time_limit seconds (or max_samples); on_progress, if given, is called from
  /// the calling thread about once a second.
  prrt_result solve(const std::function<void(const progress&)>& on_progress = {});

  const collision_checker& checker() const noexcept { return checker_; }
  const prrt_options& options() const noexcept { return options_; }
  double range() const noexcept { return range_; }

  /// Every node of the tree (after solve).
  std::vector<const node*> nodes() const;
  /// Checks the tree after solve: every node reaches the root in at most nodes().size() steps (no
  /// cycle), every link cost equals parent cost + edge length exactly, and equals the cost summed
  /// along the chain from the root. Returns an empty string when all hold, else the first problem.
  std::string check_tree() const;
  /// The edge length the planner uses (cknn's se3 distance with the options' weights).
  double edge_length(const node* a, const node* b) const;

 private:
  struct worker;
  struct candidate;
  struct extension;
  // One worker's loop, and the named steps of its iterations: iterate draws a sample, extends the
  // tree towards it, searches the new state's neighbours, makes its node and candidate parents,
  // chooses the parent, links the node, records it if it reaches the goal, and rewires the
  // neighbours through it. A step that returns null or false ends the iteration.
  void run_worker(worker& w);
  void iterate(worker& w);
  std::optional<extension> extend(worker& w, const pose& x_rand, bool goal_sample);
  node* make_node(worker& w, const extension& e, bool goal_sample);  // into w.candidates too
  node* choose_parent(worker& w, const node* x);  // the cheapest candidate with a linkable edge
  bool linkable(worker& w, candidate& c, const node* from, const node* to);
  bool link_node(worker& w, node* parent, node* x);  // false: x's cost would not rise
  void record_goal(worker& w, node* x);
  void rewire_neighbours(worker& w, node* x, const node* parent);
  void relax_subtree(worker& w, node* from);
  void neighbours(worker& w, const pose& x);  // k- or r-nearest of x into w.near, timed
  bool reparent(worker& w, node* c);          // the cheapest valid parent among c's neighbours
  bool relax_child(worker& w, const node* p, node* c);
  bool try_rewire(worker& w, node* c, node* p, double d);
  const link* new_link(worker& w, const node* parent, double cost);
  void push_child(worker& w, node* parent, node* child);
  // certify_mode::path, after the threads have joined: certifies the best path's motions; when
  // one fails, the node it reaches, or else the next one towards the goal, gets as parent its
  // cheapest neighbour outside that node's subtree whose motion certifies (the subtree's costs
  // are recomputed, and may rise), and the new best path is certified in turn.
  void certify_best_path(prrt_result& result);
  bool reattach(worker& w, node* v, const node* refuted,
                std::map<std::pair<const node*, const node*>, double>& floors);
  void restate_subtree(worker& w, node* from);  // exact costs below from, after a reattachment
  double best_goal_cost() const;
  // While the workers run: whether every motion of the current best path certifies (a
  // certify_mode::path run that stops on its first solution stops at the first that does).
  bool best_path_certifies(collision_checker::context& ctx) const;
  std::vector<pose> best_path() const;

  prrt_options options_;
  scene scene_;
  collision_checker checker_;
  std::unique_ptr<nn_index> nn_;
  bool certify_edges_;  // options_.certify == certify_mode::edges
  double range_, k_rrt_, k_rrg_, r_rrt_;
  double min_edge_;  // a neighbour this close to a new state is that state (1e-9 of the extent)
  node* root_ = nullptr;
  std::deque<node> root_arena_;
  std::deque<link> root_links_;
  std::vector<std::unique_ptr<worker>> workers_;
  cknn::se3<> space_;
  std::chrono::steady_clock::time_point start_time_;
  // [goals.push] push-only list of goal nodes (an entry's child is the goal node), entries from the
  // pushing worker's arena. acq_rel CAS / acquire loads: a reader that sees an entry sees its
  // fields and the goal node's first link. Read by the monitor for the best cost.
  std::atomic<child_entry*> goals_{nullptr};
  // [stop.flag] relaxed: set by the monitor when time is up; workers poll it. It publishes nothing
  // (results are read after join, which synchronises).
  std::atomic<bool> stop_{false};
  // [first.solution] relaxed CAS from -1: nanoseconds from start_time_ to the first goal node (-1:
  // none), set by the first worker to link one. A statistic, read after join.
  std::atomic<std::int64_t> first_solution_ns_{-1};
  // [first.samples] relaxed: samples drawn by all workers when the first goal node was linked (0:
  // none), written by the worker that set first_solution_ns_ first. A statistic, read after join.
  std::atomic<std::uint64_t> first_solution_samples_{0};
};

}  // namespace cknn::planner
