// A small fork-join thread pool for the mesh rasterizer.
#pragma once

#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <exception>
#include <functional>
#include <mutex>
#include <thread>
#include <vector>

namespace nerfvins::mesh {

/// `num_threads - 1` worker threads plus the calling thread. ParallelFor
/// hands tasks out dynamically (an atomic counter) and returns when all are
/// done. One ParallelFor at a time (the renderer instance is single-caller).
class ThreadPool {
 public:
  /// num_threads >= 1 (values < 1 are treated as 1).
  explicit ThreadPool(int num_threads);
  ~ThreadPool();
  ThreadPool(const ThreadPool&) = delete;
  ThreadPool& operator=(const ThreadPool&) = delete;

  int num_threads() const { return static_cast<int>(workers_.size()) + 1; }

  /// Runs fn(task, thread) for every task in [0, num_tasks); `thread` is in
  /// [0, num_threads()) and identifies the executing thread (0 = caller), so
  /// fn can use per-thread scratch space. If fn throws, the remaining tasks
  /// are skipped and the first exception is rethrown here.
  void ParallelFor(int num_tasks, const std::function<void(int task, int thread)>& fn);

 private:
  void WorkerLoop(int thread_index);
  void RunTasks(int thread_index);

  std::vector<std::thread> workers_;
  std::mutex mu_;
  std::condition_variable work_cv_;
  std::condition_variable done_cv_;
  const std::function<void(int, int)>* job_ = nullptr;
  int num_tasks_ = 0;
  std::atomic<int> next_task_{0};
  int busy_workers_ = 0;
  uint64_t generation_ = 0;
  bool stop_ = false;
  std::exception_ptr error_;
};

}  // namespace nerfvins::mesh
