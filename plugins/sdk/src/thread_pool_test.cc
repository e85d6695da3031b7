#include "nerfvins/sdk/thread_pool.h"

#include <gtest/gtest.h>

#include <atomic>
#include <numeric>
#include <set>
#include <stdexcept>
#include <thread>
#include <vector>

namespace nerfvins {
namespace {

TEST(ThreadPool, RunsEveryTaskOnceAndPropagatesExceptions) {
  for (int threads : {1, 2, 4}) {
    ThreadPool pool(threads);
    EXPECT_EQ(pool.num_threads(), threads);
    std::vector<std::atomic<int>> hits(1000);
    for (int rep = 0; rep < 3; ++rep) {
      pool.ParallelFor(1000, [&](int t, int worker) {
        ASSERT_GE(worker, 0);
        ASSERT_LT(worker, threads);
        hits[t].fetch_add(1);
      });
    }
    for (auto& h : hits) EXPECT_EQ(h.load(), 3);
    EXPECT_THROW(pool.ParallelFor(100,
                                  [&](int t, int) {
                                    if (t == 37) throw std::runtime_error("task 37");
                                  }),
                 std::runtime_error);
    // Still usable afterwards.
    std::atomic<int> n{0};
    pool.ParallelFor(10, [&](int, int) { n.fetch_add(1); });
    EXPECT_EQ(n.load(), 10);
  }
}

TEST(ThreadPool, TheFirstExceptionWinsAndTheRestIsSkipped) {
  ThreadPool pool(3);
  std::atomic<int> ran{0};
  try {
    pool.ParallelFor(100000, [&](int t, int) {
      ran.fetch_add(1);
      if (t >= 10) throw std::runtime_error("task " + std::to_string(t));
    });
    FAIL() << "ParallelFor must rethrow";
  } catch (const std::runtime_error& e) {
    EXPECT_EQ(std::string(e.what()).rfind("task ", 0), 0u) << e.what();
  }
  EXPECT_LT(ran.load(), 100000) << "the remaining tasks are skipped after a failure";
}

TEST(ThreadPool, ThreadsDefaultToTheHardwareAndTheCallerIsWorkerZero) {
  ThreadPool automatic(0);
  EXPECT_EQ(automatic.num_threads(),
            static_cast<int>(std::max(1u, std::thread::hardware_concurrency())));
  ThreadPool inline_pool(1);
  const std::thread::id caller = std::this_thread::get_id();
  std::set<std::thread::id> ids;
  inline_pool.ParallelFor(5, [&](int, int worker) {
    EXPECT_EQ(worker, 0);
    ids.insert(std::this_thread::get_id());
  });
  EXPECT_EQ(ids, std::set<std::thread::id>{caller}) << "one thread runs everything inline";
  // Zero or negative task counts do nothing.
  int calls = 0;
  inline_pool.ParallelFor(0, [&](int, int) { ++calls; });
  inline_pool.ParallelFor(-3, [&](int, int) { ++calls; });
  EXPECT_EQ(calls, 0);
}

TEST(ThreadPool, PerTaskOutputsReduceDeterministically) {
  // The pattern the renderers use: each task writes its own slot, the caller
  // reduces in task order, so the sum is the same for every thread count.
  std::vector<double> sums;
  for (int threads : {1, 2, 3, 8}) {
    ThreadPool pool(threads);
    std::vector<double> part(257, 0.0);
    pool.ParallelFor(257, [&](int t, int) {
      double s = 0;
      for (int i = 0; i < 1000; ++i) s += 1.0 / (1.0 + t * 1000 + i);
      part[t] = s;
    });
    sums.push_back(std::accumulate(part.begin(), part.end(), 0.0));
  }
  for (double s : sums) EXPECT_EQ(s, sums.front());
}

}  // namespace
}  // namespace nerfvins
