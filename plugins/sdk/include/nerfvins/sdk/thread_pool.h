// ThreadPool: a small fixed-size fork-join pool for data-parallel loops, the
// one the renderer plugins share (radiance-field training and rendering, mesh
// rasterization).
//
// ParallelFor(n, fn) runs fn(task, worker) for every task in [0, n) and
// returns when all are done. The calling thread takes part as worker 0, so a
// pool of one thread runs everything inline; `worker` identifies the executing
// thread, so fn can use per-worker scratch space. Tasks are handed out in
// increasing order through an atomic counter; results must not depend on which
// worker ran a task (write per-task outputs and reduce them in task order to
// stay deterministic). An exception thrown by a task is caught on its worker,
// the remaining tasks are skipped, and the first exception is rethrown on the
// calling thread after the loop finished; no exception crosses a thread
// boundary otherwise. One ParallelFor at a time (a pool belongs to one
// renderer instance, which one thread uses at a time).
#pragma once

#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <exception>
#include <functional>
#include <mutex>
#include <thread>
#include <vector>

namespace nerfvins {

class ThreadPool {
 public:
  /// num_threads <= 0 uses std::thread::hardware_concurrency() (at least 1).
  explicit ThreadPool(int num_threads = 0);
  ~ThreadPool();
  ThreadPool(const ThreadPool&) = delete;
  ThreadPool& operator=(const ThreadPool&) = delete;

  /// Number of workers including the calling thread.
  int num_threads() const { return static_cast<int>(workers_.size()) + 1; }

  /// fn(task, worker) for task in [0, num_tasks); worker in [0, num_threads()).
  /// Not reentrant: do not call ParallelFor from inside a task.
  void ParallelFor(int num_tasks, const std::function<void(int task, int worker)>& fn);

 private:
  void WorkerLoop(int worker);
  void RunTasks(int worker);

  std::vector<std::thread> workers_;
  std::mutex mu_;
  std::condition_variable start_cv_;
  std::condition_variable done_cv_;
  uint64_t generation_ = 0;
  bool stop_ = false;
  int active_ = 0;  // workers still inside the current job
  const std::function<void(int, int)>* fn_ = nullptr;
  int num_tasks_ = 0;
  std::atomic<int> next_task_{0};
  std::exception_ptr error_;
};

}  // namespace nerfvins
