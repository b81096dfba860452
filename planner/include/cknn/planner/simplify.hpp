#pragma once
// SPDX-License-Identifier: BSD-3-Clause
// cknn/planner/simplify.hpp -- shortening a found path the way OMPL's PathSimplifier does:
// shortcutting, then smoothing.
//
// Shortcutting picks two random points on the path (anywhere along its segments, by arc length,
// as OMPL's shortcutPath does) and replaces the stretch between them by the direct motion when that
// motion is valid and shorter. Smoothing then moves every interior state halfway towards the
// midpoint of its neighbours (one B-spline-like pass, as OMPL's smoothBSpline) when both new
// motions are valid and the path gets shorter, after subdividing segments longer than the
// planner's steering range. Every new motion is checked with the checker's sampled motion check
// and, when `certify` is on, certified continuous (collision_checker::certified_floor), so the
// simplified path is as safe as a certified planner path. Deterministic for a given seed.
// Thread contract: a plain function; it makes its own checker context.
//
//   cknn::planner::simplify_options o;  o.certify = true;
//   std::vector<cknn::planner::pose> shorter = cknn::planner::simplify_path(checker, path, o);
#include <cstddef>
#include <cstdint>
#include <vector>

#include "cknn/planner/collision.hpp"
#include "cknn/planner/scene.hpp"

namespace cknn::planner {

struct simplify_options {
  std::uint64_t seed = 1;
  std::size_t shortcut_attempts = 0;  ///< 0: 20 per state of the input path, at least 100
  std::size_t smooth_passes = 5;      ///< smoothing passes (each followed by one shortcut round)
  double max_segment = 0;  ///< subdivide segments longer than this before smoothing (0: no)
  bool certify = true;     ///< certify every new motion continuously as well
};

/// The length of a path in the checker's metric.
double path_cost(const metric_weights& w, const std::vector<pose>& path);

/// A path from the same start to the same goal that is never longer than `path` and whose every
/// motion passes the checks above. A path with fewer than 3 states is returned unchanged.
std::vector<pose> simplify_path(const collision_checker& checker, std::vector<pose> path,
                                const simplify_options& options = {});

}  // namespace cknn::planner
