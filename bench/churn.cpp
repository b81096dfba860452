// SPDX-License-Identifier: BSD-3-Clause
// bench/churn.cpp -- the churn workload (see churn.hpp).
#include "churn.hpp"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <thread>

#include "peers.hpp"

namespace cknn_bench {
namespace {

enum class pattern { window, random };

/// Keys by id: ids [0, total) are the values in insert order, [total, total + queries) the
/// current query points (rewritten between measurements, never while a structure reads them).
template <class Keys>
struct churn_keys {
  using keys_type = Keys;
  using space_type = typename Keys::space_type;
  using key_type = typename Keys::key_type;
  churn_keys(pattern p, std::size_t live, std::size_t ids, std::size_t query_count,
             std::uint64_t seed)
      : space(Keys::space()), n(live), total(ids), queries(query_count), rng(seed) {
    keys.reserve(total + queries);
    for (std::size_t i = 0; i < total; ++i) {
      key_type k = Keys::draw(rng);
      if (p == pattern::window) first(k).x() = double(i) / double(n);  // the front advances along x
      keys.push_back(k);
    }
    keys.resize(total + queries);
  }
  static Eigen::Vector3d& first(Eigen::Vector3d& k) { return k; }
  static Eigen::Vector3d& first(std::tuple<Eigen::Vector3d, Eigen::Quaterniond>& k) {
    return std::get<0>(k);
  }
  /// Query points like the live values: for a window, x within the live span ending at `front`.
  void draw_queries(pattern p, std::size_t front) {
    for (std::size_t i = 0; i < queries; ++i) {
      key_type k = Keys::draw(rng);
      if (p == pattern::window)
        first(k).x() =
            (double(front) - double(n) * std::uniform_real_distribution<double>(0, 1)(rng)) /
            double(n);
      keys[total + i] = k;
    }
  }
  id_t query(std::size_t i) const { return static_cast<id_t>(total + i % queries); }
  const key_type& key(id_t i) const { return keys[i]; }
  double distance(id_t a, id_t b) const { return space.distance(keys[a], keys[b]); }
  space_type space;
  std::size_t n, total, queries;
  std::mt19937_64 rng;
  std::vector<key_type> keys;
};

/// The k nearest distances from query q in s, ascending: those s reports, or, where it reports
/// none (OMPL), the workload's distance to each id it returned.
template <class S, class W>
void nearest_distances(const S& s, const W& w, id_t q, std::size_t k, std::vector<double>& out) {
  thread_local std::vector<hit> hits;
  s.nearest_k(q, k, hits);
  out.clear();
  for (const hit& h : hits)
    out.push_back(std::isnan(h.distance) ? w.distance(h.id, q) : h.distance);
}

// ---- the run ------------------------------------------------------------------------------------

/// The live values of one churning thread: a ring for the window, a vector for random churn.
struct live_set {
  std::vector<id_t> ids;
  std::size_t head = 0;  // window: the oldest; random: the slot taken last
  id_t take(pattern p, std::mt19937_64& rng) {
    if (p == pattern::random)
      head = std::uniform_int_distribution<std::size_t>(0, ids.size() - 1)(rng);
    return ids[head];
  }
  /// Puts new_id where take() found the erased one.
  void replace(pattern p, id_t new_id) {
    ids[head] = new_id;
    if (p == pattern::window) head = (head + 1) % ids.size();
  }
};

/// How many values a checkpoint inserts into the fresh structure of n values, after its queries:
/// the next ids of the churn (drawn as its inserts are), timed as inserts into a tree of that size.
std::size_t later_inserts(std::size_t n) { return std::max<std::size_t>(n / 20, 500); }

/// Where finished rows go: into the results and, flushed at once, into the run's churn.csv, so
/// that a run stopped early keeps every row it measured.
struct churn_sink {
  results& res;
  const environment& env;
  std::ofstream csv;
  void add(const row& r) {
    res.rows.push_back(r);
    write_csv_row(csv, env, r);
    csv.flush();
  }
};

/// The k nearest distances from query q among the live values, by brute force (sorted).
template <class W>
std::vector<double> brute_force_k(const W& w, const std::vector<live_set>& live, id_t q,
                                  std::size_t k) {
  std::vector<double> d;
  for (const auto& l : live)
    for (id_t v : l.ids) d.push_back(w.distance(v, q));
  k = std::min(k, d.size());
  std::partial_sort(d.begin(), d.begin() + static_cast<std::ptrdiff_t>(k), d.end());
  d.resize(k);
  return d;
}

template <erases S, class W>
void churn_one(const options& opt, churn_sink& sink, const std::string& name, locking sync, W& w,
               pattern p, const std::string& workload, const std::vector<std::size_t>& checkpoints,
               const std::string& mode) {
  results& res = sink.res;
  const std::size_t n = w.n, churners = mode == "2c" ? 2 : 1, batch = opt.churn_batch;
  const auto run_start = clock_type::now();
  const double budget_ns = opt.churn_budget_s * 1e9;
  std::fprintf(stderr, "churn: %s %s n=%zu threads %s: started\n", name.c_str(), workload.c_str(),
               n, mode.c_str());
  std::vector<live_set> live(churners);
  for (std::size_t t = 0; t < churners; ++t) live[t].ids.reserve(n / churners + 1);
  std::mt19937_64 pick(opt.seed + 7);
  const double heap0 = heap_in_use();
  // Heap that the results take after heap0 (rows, error texts): not the churned structure's.
  // With many checkpoints at 10^4 values it was 10-20 bytes per live value by the 40th.
  double bookkeeping = 0;
  auto record = [&](const row& r) {
    const double before = heap_in_use();
    sink.add(r);
    bookkeeping += heap_in_use() - before;
  };
  auto churned = std::make_unique<S>(w, w.total);
  for (id_t i = 0; i < n; ++i) churned->insert(i), live[i % churners].ids.push_back(i);
  std::size_t next =
      n;  // next id to insert; thread t inserts ids next + t, next + t + churners, ...
  std::size_t done_windows = 0;
  std::atomic<bool> stop_queries{false};
  for (std::size_t cp : checkpoints) {
    // Churn up to cp windows, timed per thread.
    const std::size_t steps = (cp - done_windows) * n;
    std::vector<double> busy(churners, 0);
    std::atomic<bool> over_budget{false};  // relaxed: a stop request, publishes nothing
    std::atomic<std::size_t> queried{0};
    std::atomic<double> query_ns{0};
    stop_queries.store(false);
    std::thread reader;
    if (mode == "2q")
      reader = std::thread([&] {
        std::vector<double> out;
        std::size_t q = 0;
        const auto t0 = clock_type::now();
        while (!stop_queries.load(std::memory_order_relaxed))
          nearest_distances(*churned, w, w.query(q++), 1, out);
        query_ns.store(ns_since(t0));
        queried.store(q);
      });
    std::vector<std::thread> pool;
    for (std::size_t t = 0; t < churners; ++t)
      pool.emplace_back([&, t] {
        std::mt19937_64 rng(opt.seed + 100 * t + cp);
        std::vector<id_t> olds, news;
        const auto t0 = clock_type::now();
        for (std::size_t s = t, done = 0; s < steps; s += churners, ++done) {
          if ((done & 1023) == 0 &&
              (over_budget.load(std::memory_order_relaxed) || ns_since(run_start) > budget_ns)) {
            over_budget.store(true, std::memory_order_relaxed);
            break;
          }
          const id_t new_id = static_cast<id_t>(next + s);
          if (batch == 1) {
            const id_t old_id = live[t].take(p, rng);
            churned->erase(old_id);
            churned->insert(new_id);
            live[t].replace(p, new_id);
            continue;
          }
          // Batched: take `batch` values (random churn draws again rather than take an id of this
          // batch, not inserted yet), erase them in one call, then insert the new ones.
          id_t old_id;
          do old_id = live[t].take(p, rng);
          while (!olds.empty() && old_id >= news.front());
          olds.push_back(old_id), news.push_back(new_id);
          live[t].replace(p, new_id);
          if (olds.size() < batch && s + churners < steps) continue;
          churned->erase_each(olds);
          for (id_t i : news) churned->insert(i);
          olds.clear(), news.clear();
        }
        // Stopped by the budget mid-batch: the checkpoint is dropped, but the structure must
        // still hold the live sets.
        if (!olds.empty()) {
          churned->erase_each(olds);
          for (id_t i : news) churned->insert(i);
        }
        busy[t] = ns_since(t0);
      });
    for (auto& th : pool) th.join();
    stop_queries.store(true);
    if (reader.joinable()) reader.join();
    if (over_budget.load()) {  // the checkpoint is incomplete: nothing of it is reported
      std::fprintf(
          stderr,
          "churn: %s %s n=%zu threads %s: stopped during window %zu of %zu, past the %.0f s "
          "budget (--churn-budget-s)\n",
          name.c_str(), workload.c_str(), n, mode.c_str(), done_windows + 1, cp,
          opt.churn_budget_s);
      return;
    }
    next += steps, done_windows = cp;
    const double churned_bytes = heap_in_use() - heap0 - bookkeeping;

    // A fresh structure holding the same live values, built by inserts in random order.
    std::vector<id_t> values;
    for (const auto& l : live) values.insert(values.end(), l.ids.begin(), l.ids.end());
    std::shuffle(values.begin(), values.end(), pick);
    const double heap1 = heap_in_use();
    auto fresh = std::make_unique<S>(w, w.total);
    const auto tf = clock_type::now();
    for (id_t v : values) fresh->insert(v);
    const double insert_ns = ns_since(tf) / double(values.size());
    const double fresh_bytes = heap_in_use() - heap1;

    // Queries on both, interleaved; answers compared (distances of the 16 nearest), and every
    // 128th query's against brute force over the live values.
    w.draw_queries(p, next);
    std::size_t checked = 0, errors = 0;
    std::vector<double> a, b;
    auto mismatch = [&](const char* what) {
      if (errors++ < 3) {
        const double before = heap_in_use();
        res.errors.push_back(name + " " + workload + " n=" + std::to_string(n) + " " + mode + " w" +
                             std::to_string(cp) + ": " + what);
        bookkeeping += heap_in_use() - before;
      }
    };
    for (std::size_t q = 0; q < w.queries; q += 16) {
      nearest_distances(*churned, w, w.query(q), k_query, a);
      nearest_distances(*fresh, w, w.query(q), k_query, b);
      ++checked;
      if (a != b) mismatch("churned and fresh answers differ");
      if (q % 128 == 0) {
        const std::vector<double> want = brute_force_k(w, live, w.query(q), k_query);
        bool same = a.size() == want.size();
        for (std::size_t j = 0; same && j < a.size(); ++j) same = close(a[j], want[j]);
        ++checked;
        if (!same) mismatch("churned answer differs from brute force");
      }
    }
    const std::size_t repeats = std::max<std::size_t>(opt.repeats, 3);
    for (std::size_t k : {std::size_t{1}, k_query}) {
      std::vector<double> tc, tfr;
      for (std::size_t r = 0; r < repeats; ++r)
        for (int which = 0; which < 2; ++which) {
          const S& s = which ? *fresh : *churned;
          const auto t0 = clock_type::now();
          for (std::size_t q = 0; q < w.queries; ++q) nearest_distances(s, w, w.query(q), k, a);
          (which ? tfr : tc).push_back(ns_since(t0) / double(w.queries));
        }
      for (int which = 0; which < 2; ++which) {
        const auto& t = which ? tfr : tc;
        row r;
        r.structure = name, r.workload = workload, r.size = n,
        r.threads = churners + (mode == "2q" ? 1 : 0);
        r.op = mode + "/w" + std::to_string(cp) + "/nearest-" + std::to_string(k) +
               (which ? "/fresh" : "/churned");
        r.locking = locking_name(sync);
        r.k = k, r.repeats = repeats, r.ops = w.queries * repeats;
        r.ns_min = *std::min_element(t.begin(), t.end()), r.ns_median = median_of(t),
        r.ns_max = *std::max_element(t.begin(), t.end());
        const S& measured = which ? *fresh : *churned;
        const double heap_bytes = which ? fresh_bytes : churned_bytes;
        r.memory = per_value(heap_bytes, measured.shape(), double(values.size()));
        if (k == 1 && !which) r.checked = checked, r.errors = errors;
        record(r);
      }
    }
    // Inserts into the fresh structure now that it holds n values: what one churn step's insert
    // is compared with (the build above averages over sizes 0 to n).
    const std::size_t later = later_inserts(n);
    const auto tl = clock_type::now();
    for (std::size_t i = 0; i < later; ++i) fresh->insert(static_cast<id_t>(next + i));
    const double insert_at_n_ns = ns_since(tl) / double(later);
    // As many erases from the fresh structure, chosen as the pattern chooses them (the oldest
    // values for the window, random ones otherwise): an erase's own cost without the churn
    // behind it, too few to reach a survey (every n / 4 erases in cknn). With the insert above
    // it is what one step costs on a fresh tree, the floor under the erase+insert row. Then as
    // many again (the next oldest, or other random ones) erased 16 to a call (cknn's range
    // erase), timed apart.
    const std::size_t erases = std::min(later, n / 16);
    if (p == pattern::window)
      std::partial_sort(values.begin(), values.begin() + static_cast<std::ptrdiff_t>(2 * erases),
                        values.end());
    const auto te = clock_type::now();
    for (std::size_t i = 0; i < erases; ++i) fresh->erase(values[i]);
    const double erase_at_n_ns = ns_since(te) / double(erases);
    std::vector<id_t> chunk;
    const auto tr = clock_type::now();
    for (std::size_t i = erases; i < 2 * erases; i += 16) {
      chunk.assign(values.begin() + static_cast<std::ptrdiff_t>(i),
                   values.begin() + static_cast<std::ptrdiff_t>(std::min(i + 16, 2 * erases)));
      fresh->erase_each(chunk);
    }
    const double erase16_at_n_ns = ns_since(tr) / double(erases);
    row ch;
    ch.structure = name, ch.workload = workload, ch.size = n,
    ch.threads = churners + (mode == "2q" ? 1 : 0);
    ch.locking = locking_name(sync);
    ch.repeats = 1, ch.ops = steps;
    ch.op = mode + "/w" + std::to_string(cp) + "/erase+insert";
    const double churn_ns =
        *std::max_element(busy.begin(), busy.end()) * double(churners) / double(steps);
    ch.ns_min = ch.ns_median = ch.ns_max = churn_ns;
    record(ch);
    ch.op = mode + "/w" + std::to_string(cp) + "/insert-fresh";
    ch.ops = values.size();
    ch.ns_min = ch.ns_median = ch.ns_max = insert_ns;
    record(ch);
    ch.op = mode + "/w" + std::to_string(cp) + "/insert-at-n";
    ch.ops = later;
    ch.ns_min = ch.ns_median = ch.ns_max = insert_at_n_ns;
    record(ch);
    ch.op = mode + "/w" + std::to_string(cp) + "/erase-at-n";
    ch.ops = erases;
    ch.ns_min = ch.ns_median = ch.ns_max = erase_at_n_ns;
    record(ch);
    ch.op = mode + "/w" + std::to_string(cp) + "/erase16-at-n";
    ch.ns_min = ch.ns_median = ch.ns_max = erase16_at_n_ns;
    record(ch);
    if (mode == "2q" && queried.load()) {
      ch.op = mode + "/w" + std::to_string(cp) + "/nearest-1/during-churn";
      ch.k = 1, ch.ops = queried.load();
      ch.ns_min = ch.ns_median = ch.ns_max = query_ns.load() / double(queried.load());
      record(ch);
    }
    std::fprintf(
        stderr,
        "churn: %s %s n=%zu threads %s w%zu (%.0f s): erase+insert %.0f ns, insert %.0f ns and "
        "erase %.0f ns (%.0f ns by 16) at n (%.0f ns building); bytes %.0f vs %.0f\n",
        name.c_str(), workload.c_str(), n, mode.c_str(), cp, ns_since(run_start) * 1e-9, churn_ns,
        insert_at_n_ns, erase_at_n_ns, erase16_at_n_ns, insert_ns,
        churned_bytes / double(values.size()), fresh_bytes / double(values.size()));
  }
}

template <class Keys, bool WithNanoflann>
void churn_pattern(const options& opt, churn_sink& sink, pattern p, const std::string& workload) {
  for (std::size_t n : opt.sizes) {
    if (n < 1000) continue;
    // Windows measured (--churn-windows, in increasing order); at most 2.2 * 10^7 keys are
    // generated past 10 windows, so by default 10^6 stops after 20.
    std::vector<std::size_t> checkpoints;
    for (std::size_t cp : opt.churn_windows)
      if (cp <= 10 || n * (cp + 1) <= 22000000)
        checkpoints.push_back(cp);
      else
        std::fprintf(
            stderr,
            "churn: %s n=%zu: no comparison after %zu windows (more than 2.2 * 10^7 keys)\n",
            workload.c_str(), n, cp);
    if (checkpoints.empty()) continue;
    // Beyond the last window's ids, the ids a checkpoint inserts into the fresh structure.
    const std::size_t total = n * (checkpoints.back() + 1) + later_inserts(n);
    churn_keys<Keys> w(p, n, total, opt.quick ? 256 : 2000, opt.seed);
    for (const std::string mode : {"1", "2q", "2c"}) {
      using keys = churn_keys<Keys>;
      if (opt.wants("cknn-concurrent"))
        churn_one<cknn_tree<keys, cknn::concurrent>>(
            opt, sink, "cknn-concurrent", locking::concurrent, w, p, workload, checkpoints, mode);
      // The peers sit behind one lock, so their 2-thread modes only show that lock; they run at
      // n <= 10^4, where they finish within the budget.
      if (mode != "1" && n > 10000) continue;
      if constexpr (WithNanoflann)
        if (opt.wants("nanoflann-dynamic"))
          churn_one<rw_locked<nanoflann_dynamic<keys, true>>>(opt, sink, "nanoflann-dynamic",
                                                              locking::bench_lock, w, p, workload,
                                                              checkpoints, mode);
      if (opt.wants("ompl-gnat"))
        churn_one<rw_locked<ompl_gnat<keys>>>(opt, sink, "ompl-gnat", locking::bench_lock, w, p,
                                              workload, checkpoints, mode);
    }
  }
}

}  // namespace

void run_churn(const options& opt, results& res, const environment& env) {
  churn_sink sink{res, env, std::ofstream(opt.out_dir + "/churn.csv")};
  write_csv_header(sink.csv, env);
  sink.csv.flush();
  churn_pattern<r3_keys, true>(opt, sink, pattern::window, "churn-r3-window");
  churn_pattern<se3_keys, false>(opt, sink, pattern::random, "churn-se3-random");
}

}  // namespace cknn_bench
