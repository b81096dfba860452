#pragma once
// SPDX-License-Identifier: BSD-3-Clause
// cknn/ompl.hpp -- cknn's kd_tree as an OMPL nearest-neighbour structure (ompl::NearestNeighbors).
//
// Use it to give an OMPL planner exact nearest-neighbour search by cknn instead of OMPL's GNAT:
// `se3_nearest_neighbors<T>` for `ompl::base::SE3StateSpace`, `real_vector<N>::nearest_neighbors`
// (that is, `real_vector_nearest_neighbors<T, N>`) for an N-dimensional `RealVectorStateSpace`.
// T is what the planner stores: `ompl::base::State*`, or a pointer to anything with a public
// `state` member (the planners' `Motion*`). Coordinates are read from the state when an element
// is added, removed or used as a query; the tree keeps its own copy of them, so once `remove`
// has returned the element is never touched again and the caller may free it at once. An element's
// state must not change while the element is stored (as for OMPL's own structures).
//
// The metric equals OMPL's distance for the space: SE(3) d = w_p |p1 - p2| + w_r acos|q1 . q2|
// (the SO(3) part in [0, pi/2]) with w_p, w_r the state space's subspace weights, (1, 1) by
// default; R^N the Euclidean distance. One difference is OMPL's: its SO(3) distance is 0 whenever
// |q1 . q2| > 1 - 1e-9 (half-angles below acos(1 - 1e-9) ~ 4.5e-5 rad), where cknn returns the true
// half-angle; elsewhere the two agree to rounding (~1e-12).
//
// Other SE(3) weights: the planner default-constructs its structure, so give the weights in a
// subclass, and set the same ones on the state space:
//   template <class T> struct my_nn : cknn::ompl::se3_nearest_neighbors<T> {
//     my_nn() : cknn::ompl::se3_nearest_neighbors<T>(1.0, 100.0) {} };
//   space->setSubspaceWeight(1, 100.0); planner->setNearestNeighbors<my_nn>();
// A mismatch is caught: the first `metric_checks` calls of `nearest` after `setDistanceFunction`
// compare the adapter's distance with the planner's distance function and throw ompl::Exception
// when they differ (out of the planner's solve, which in OMPL 1.5 does not free the motion it was
// building: a misconfiguration to fix, not to recover from).
//
// Thread contract: none, like OMPL's GNATNoThreadSafety: one call at a time, const queries
// included (they reuse a scratch buffer). OMPL planners call their structure from one thread;
// parallel planners lock around it. The tree therefore uses the `single_thread` policy: the
// `concurrent` one would pay an atomic read-modify-write for the leaf lock of every add and
// remove and defer freeing every leaf replaced by a split, for readers that never exist here.
//
//   auto planner = std::make_shared<ompl::geometric::RRTstar>(si);
//   planner->setNearestNeighbors<cknn::ompl::se3_nearest_neighbors>();
//   planner->setNearestNeighbors<cknn::ompl::real_vector<3>::nearest_neighbors>();  // R^3 instead
#include <ompl/base/State.h>
#include <ompl/base/spaces/RealVectorStateSpace.h>
#include <ompl/base/spaces/SE3StateSpace.h>
#include <ompl/datastructures/NearestNeighbors.h>
#include <ompl/util/Exception.h>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <concepts>
#include <cstddef>
#include <optional>
#include <stdexcept>
#include <string>
#include <type_traits>
#include <vector>

#include "cartesian.hpp"
#include "kd_tree.hpp"
#include "lp.hpp"
#include "neighbor.hpp"
#include "policy.hpp"

// Inside namespace cknn, `ompl::` names cknn::ompl: OMPL's own names are spelt `::ompl::` here.
namespace cknn::ompl {

/// What an adapter can store: an OMPL state pointer, or a pointer to something with a public
/// `state` member convertible to `const ompl::base::State*`.
template <class T>
concept element = std::convertible_to<T, const ::ompl::base::State*> ||
    (std::is_pointer_v<T>&& requires(const T& e) {
      { e->state } -> std::convertible_to<const ::ompl::base::State*>;
    });

/// The state an element stands for. Throws: std::invalid_argument for a null element or state.
template <element T>
const ::ompl::base::State* state_of(const T& e) {
  const ::ompl::base::State* s = nullptr;
  if constexpr (std::convertible_to<T, const ::ompl::base::State*>) {
    s = e;
  } else {
    if (e == nullptr) throw std::invalid_argument("cknn::ompl: the element is a null pointer");
    s = e->state;
  }
  if (s == nullptr)
    throw std::invalid_argument("cknn::ompl: the element's state is a null pointer");
  return s;
}

// clang-format off
/// How an adapter turns an OMPL state space into a cknn space.
template <class R>
concept state_reader = std::copy_constructible<R> && requires(const R& r, const ::ompl::base::State* s) {
  typename R::space_type;                                // the cknn space
  requires space<typename R::space_type>;
  { r.space() } -> std::convertible_to<const typename R::space_type&>;  // its metric is OMPL's
  { r.key(s) } -> std::same_as<typename R::space_type::key_type>;      // a state's coordinates
  { r.ompl_slack() } -> std::same_as<double>;  // how far OMPL's distance may lie from space()'s
                                               // beyond rounding (see the header comment)
};
// clang-format on

/// Half-angle below which OMPL 1.5's SO3StateSpace::distance returns 0 instead of acos|q1 . q2|:
/// it does so when |q1 . q2| > 1 - 1e-9.
inline const double ompl_so3_zero_radius = std::acos(1.0 - 1e-9);

/// Reads `ompl::base::SE3StateSpace` states as keys of cknn::se3<>.
class se3_reader {
 public:
  using space_type = se3<>;

  /// Throws: std::invalid_argument unless both weights are positive and finite.
  se3_reader(double position_weight, double rotation_weight)
      : space_(position_weight, rotation_weight) {}

  const space_type& space() const noexcept { return space_; }
  space_type::key_type key(const ::ompl::base::State* s) const {
    const auto* state = static_cast<const ::ompl::base::SE3StateSpace::StateType*>(s);
    const auto& r = state->rotation();
    // OMPL stores (x, y, z, w); Eigen's constructor takes (w, x, y, z).
    return {Eigen::Vector3d{state->getX(), state->getY(), state->getZ()},
            Eigen::Quaterniond{r.w, r.x, r.y, r.z}};
  }
  double ompl_slack() const { return space_.weight(1) * ompl_so3_zero_radius; }

 private:
  space_type space_;
};

/// Reads the states of an N-dimensional `ompl::base::RealVectorStateSpace` as keys of cknn::l2<N>.
/// OMPL states do not carry their dimension: N must be the space's.
template <int N>
class real_vector_reader {
  static_assert(N >= 1,
                "cknn::ompl: the dimension must be fixed and >= 1 (OMPL states do not carry it)");

 public:
  using space_type = l2<N>;

  const space_type& space() const noexcept { return space_; }
  typename space_type::key_type key(const ::ompl::base::State* s) const {
    const double* values =
        static_cast<const ::ompl::base::RealVectorStateSpace::StateType*>(s)->values;
    return Eigen::Map<const typename space_type::key_type>(values);
  }
  double ompl_slack() const { return 0.0; }

 private:
  space_type space_;
};

/// An ompl::NearestNeighbors<T> over a cknn kd_tree, for the state space that Reader reads.
/// Results are exact and sorted by ascending distance. See the header comment for the contract.
template <element T, state_reader Reader>
class basic_nearest_neighbors : public ::ompl::NearestNeighbors<T> {
  using base = ::ompl::NearestNeighbors<T>;
  using space_type = typename Reader::space_type;

  struct key_of {
    Reader reader;
    typename space_type::key_type operator()(const T& e) const { return reader.key(state_of(e)); }
  };
  using tree_type = kd_tree<T, space_type, key_of, single_thread>;

 public:
  using typename base::DistanceFunction;

  /// How many nearest() calls after setDistanceFunction check the metric against it.
  static constexpr int metric_checks = 16;

  explicit basic_nearest_neighbors(Reader reader)
      : key_of_{reader}, tree_(reader.space(), key_of_) {}

  bool reportsSortedResults() const override { return true; }

  /// Sets the distance function that the next `metric_checks` nearest() calls compare with.
  void setDistanceFunction(const DistanceFunction& distance) override {
    base::setDistanceFunction(distance);
    checks_left_ = metric_checks;
  }

  void clear() override { tree_.clear(); }

  /// Throws: std::invalid_argument for a null element or state or invalid coordinates
  /// (non-finite, or a quaternion whose norm is off 1 by more than 1e-6); nothing is added.
  void add(const T& data) override { tree_.insert(data); }

  /// Adds every element of data, or none.
  /// Throws: std::invalid_argument as add(const T&); then none of data was added.
  void add(const std::vector<T>& data) override {
    std::size_t added = 0;
    try {
      for (; added < data.size(); ++added) tree_.insert(data[added]);
    } catch (...) {
      while (added > 0) tree_.erase(data[--added]);  // valid keys: cannot throw
      throw;
    }
  }

  /// Removes one stored element equal to data (found through its state, which must still be the
  /// one it was added with) and returns whether there was one. data is not used afterwards.
  /// Throws: std::invalid_argument as add(const T&); nothing is removed.
  bool remove(const T& data) override { return tree_.erase(data); }

  /// Throws: ompl::Exception("No elements found in nearest neighbors data structure") when empty,
  /// or when a metric check (see setDistanceFunction) fails; std::invalid_argument as add.
  T nearest(const T& data) const override {
    const std::optional<neighbor<T, double>> best = tree_.nearest(key_of_(data));
    if (!best) throw ::ompl::Exception("No elements found in nearest neighbors data structure");
    check_metric(data, *best);
    return best->value;
  }

  /// The min(k, size()) nearest elements, nearest first, into nbh.
  /// Throws: std::invalid_argument as add(const T&).
  void nearestK(const T& data, std::size_t k, std::vector<T>& nbh) const override {
    tree_.nearest(key_of_(data), k, found_);
    copy_found(nbh);
  }

  /// Every element at distance <= radius, nearest first, into nbh; none for a negative or NaN
  /// radius (as OMPL's structures). Throws: std::invalid_argument as add(const T&).
  void nearestR(const T& data, double radius, std::vector<T>& nbh) const override {
    const auto key = key_of_(data);  // validates data even when the radius admits nothing
    if (!(radius >= 0)) {
      nbh.clear();
      return;
    }
    tree_.within(key, radius, found_);
    copy_found(nbh);
  }

  std::size_t size() const override { return tree_.size(); }

  /// Every stored element, in no particular order, into data.
  void list(std::vector<T>& data) const override {
    data.clear();
    data.reserve(tree_.size());
    tree_.for_each([&](const T& e) { data.push_back(e); });
  }

  /// The adapter's metric between two elements. Throws: std::invalid_argument as add.
  double distance(const T& a, const T& b) const {
    return tree_.space().distance(key_of_(a), key_of_(b));
  }

 private:
  void copy_found(std::vector<T>& nbh) const {
    nbh.clear();
    nbh.reserve(found_.size());
    for (const auto& n : found_) nbh.push_back(n.value);
  }

  void check_metric(const T& query, const neighbor<T, double>& found) const {
    if (checks_left_ == 0 || !this->distFun_) return;
    --checks_left_;
    const double theirs = this->distFun_(found.value, query);
    const double tolerance = 1e-9 * std::max(1.0, found.distance) + key_of_.reader.ompl_slack();
    if (!(std::abs(theirs - found.distance) <= tolerance))
      throw ::ompl::Exception("cknn::ompl: the planner's distance " + std::to_string(theirs) +
                              " differs from the adapter's " + std::to_string(found.distance) +
                              " for the same pair: give the adapter the state space's weights "
                              "(see cknn/ompl.hpp)");
  }

  key_of key_of_;
  tree_type tree_;
  mutable std::vector<neighbor<T, double>> found_;  // scratch of nearestK / nearestR
  mutable int checks_left_ = 0;                     // metric checks still to do
};

/// The adapter for `ompl::base::SE3StateSpace`.
template <element T>
class se3_nearest_neighbors : public basic_nearest_neighbors<T, se3_reader> {
 public:
  /// Weights (1, 1), the SE3StateSpace's defaults.
  se3_nearest_neighbors() : se3_nearest_neighbors(1.0, 1.0) {}
  /// The state space's subspace weights: position (subspace 0) and rotation (subspace 1).
  /// Throws: std::invalid_argument unless both are positive and finite.
  se3_nearest_neighbors(double position_weight, double rotation_weight)
      : basic_nearest_neighbors<T, se3_reader>(se3_reader{position_weight, rotation_weight}) {}
};

/// The adapter for an N-dimensional `ompl::base::RealVectorStateSpace`. A planner takes a
/// one-parameter template: pass `real_vector<N>::nearest_neighbors`.
template <element T, int N>
class real_vector_nearest_neighbors : public basic_nearest_neighbors<T, real_vector_reader<N>> {
 public:
  real_vector_nearest_neighbors()
      : basic_nearest_neighbors<T, real_vector_reader<N>>(real_vector_reader<N>{}) {}
};

/// `real_vector<N>::nearest_neighbors` is real_vector_nearest_neighbors with N fixed, for
/// `planner->setNearestNeighbors<cknn::ompl::real_vector<3>::nearest_neighbors>()`.
template <int N>
struct real_vector {
  template <class T>
  using nearest_neighbors = real_vector_nearest_neighbors<T, N>;
};

}  // namespace cknn::ompl
