// SPDX-License-Identifier: BSD-3-Clause
// Path shortcutting and smoothing (see simplify.hpp).
#include "cknn/planner/simplify.hpp"

#include <algorithm>
#include <random>

namespace cknn::planner {

double path_cost(const metric_weights& w, const std::vector<pose>& path) {
  double c = 0;
  for (std::size_t i = 1; i < path.size(); ++i) c += distance(w, path[i - 1], path[i]);
  return c;
}

namespace {

class simplifier {
 public:
  simplifier(const collision_checker& checker, const simplify_options& o)
      : checker_(checker), ctx_(checker.make_context()), options_(o), rng_(o.seed) {}

  /// A new motion: the sampled check, then (certify) the continuous one.
  bool motion_ok(const pose& a, const pose& b) {
    if (!checker_.motion_valid(ctx_, a, b)) return false;
    return !options_.certify || checker_.certified_floor(ctx_, a, b) > 0;
  }

  double d(const pose& a, const pose& b) const { return distance(checker_.weights(), a, b); }

  /// Vertex shortcuts: two random states i < j - 1 joined directly when that motion is valid
  /// and shorter than the stretch between them.
  void shortcut_states(std::vector<pose>& path, std::size_t attempts) {
    for (std::size_t a = 0; a < attempts && path.size() > 2; ++a) {
      std::uniform_int_distribution<std::size_t> pick(0, path.size() - 1);
      std::size_t i = pick(rng_), j = pick(rng_);
      if (i > j) std::swap(i, j);
      if (j < i + 2) continue;
      double stretch = 0;
      for (std::size_t k = i + 1; k <= j; ++k) stretch += d(path[k - 1], path[k]);
      if (!(d(path[i], path[j]) < stretch) || !motion_ok(path[i], path[j])) continue;
      path.erase(path.begin() + static_cast<std::ptrdiff_t>(i + 1),
                 path.begin() + static_cast<std::ptrdiff_t>(j));
    }
  }

  /// Point shortcuts: two random points on the path (by arc length) joined directly; the pieces
  /// of the two segments they lie on are new motions too and are checked as well.
  void shortcut_points(std::vector<pose>& path, std::size_t attempts) {
    for (std::size_t a = 0; a < attempts && path.size() > 2; ++a) {
      std::vector<double> at(path.size(), 0.0);  // arc length at each state
      for (std::size_t k = 1; k < path.size(); ++k) at[k] = at[k - 1] + d(path[k - 1], path[k]);
      std::uniform_real_distribution<double> pick(0.0, at.back());
      double s1 = pick(rng_), s2 = pick(rng_);
      if (s1 > s2) std::swap(s1, s2);
      // Segment index of each point: at[i] <= s < at[i + 1].
      const auto seg = [&](double s) {
        const auto it = std::upper_bound(at.begin(), at.end(), s);
        return std::min<std::size_t>(static_cast<std::size_t>(it - at.begin()) - 1,
                                     path.size() - 2);
      };
      const std::size_t i1 = seg(s1), i2 = seg(s2);
      if (i1 == i2) continue;  // one segment is straight already
      const double len1 = at[i1 + 1] - at[i1], len2 = at[i2 + 1] - at[i2];
      const pose p1 = interpolate(path[i1], path[i1 + 1], len1 > 0 ? (s1 - at[i1]) / len1 : 0.0);
      const pose p2 = interpolate(path[i2], path[i2 + 1], len2 > 0 ? (s2 - at[i2]) / len2 : 1.0);
      const double before = at[i2 + 1] - at[i1];
      const double after = d(path[i1], p1) + d(p1, p2) + d(p2, path[i2 + 1]);
      if (!(after < before * (1 - 1e-9))) continue;
      if (!motion_ok(p1, p2) || !motion_ok(path[i1], p1) || !motion_ok(p2, path[i2 + 1])) continue;
      std::vector<pose> out(path.begin(), path.begin() + static_cast<std::ptrdiff_t>(i1 + 1));
      out.push_back(p1);
      out.push_back(p2);
      out.insert(out.end(), path.begin() + static_cast<std::ptrdiff_t>(i2 + 1), path.end());
      path = std::move(out);
    }
  }

  /// Splits segments longer than max_segment at their midpoint, where both halves pass the checks.
  void subdivide(std::vector<pose>& path) {
    if (!(options_.max_segment > 0)) return;
    std::vector<pose> out{path.front()};
    for (std::size_t k = 1; k < path.size(); ++k) {
      const pose mid = interpolate(path[k - 1], path[k], 0.5);
      if (d(path[k - 1], path[k]) > options_.max_segment && motion_ok(path[k - 1], mid) &&
          motion_ok(mid, path[k]))
        out.push_back(mid);
      out.push_back(path[k]);
    }
    path = std::move(out);
  }

  /// One smoothing pass: each interior state moves halfway to its neighbours' midpoint when that
  /// shortens the path and both new motions pass the checks.
  void smooth(std::vector<pose>& path) {
    for (std::size_t i = 1; i + 1 < path.size(); ++i) {
      const pose target = interpolate(path[i - 1], path[i + 1], 0.5);
      const pose moved = interpolate(path[i], target, 0.5);
      const double before = d(path[i - 1], path[i]) + d(path[i], path[i + 1]);
      const double after = d(path[i - 1], moved) + d(moved, path[i + 1]);
      if (after < before * (1 - 1e-9) && motion_ok(path[i - 1], moved) &&
          motion_ok(moved, path[i + 1]))
        path[i] = moved;
    }
  }

 private:
  const collision_checker& checker_;
  collision_checker::context ctx_;
  const simplify_options& options_;
  std::mt19937_64 rng_;
};

}  // namespace

std::vector<pose> simplify_path(const collision_checker& checker, std::vector<pose> path,
                                const simplify_options& options) {
  if (path.size() < 3) return path;
  simplifier s(checker, options);
  const std::size_t attempts = options.shortcut_attempts
                                   ? options.shortcut_attempts
                                   : std::max<std::size_t>(100, 20 * path.size());
  s.shortcut_states(path, attempts);
  s.shortcut_points(path, attempts);
  for (std::size_t pass = 0; pass < options.smooth_passes; ++pass) {
    s.subdivide(path);
    s.smooth(path);
    s.shortcut_states(path, attempts / 4 + 1);
  }
  return path;
}

}  // namespace cknn::planner
