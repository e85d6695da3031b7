// The registry of live sessions: admission (session cap, shutdown), ids,
// the GetStatus snapshot, and a reaper thread that joins the worker of every
// finished session, so a session's resources are freed as soon as its stream
// is done (a disconnected client's session is gone within the time its
// worker needs to finish the current estimator call).
#pragma once

#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "nerfvins/sdk/status.h"
#include "server/service/session.h"
#include "server/service/session_factory.h"

namespace nerfvins::service {

struct ServerStatusSnapshot {
  double uptime_seconds = 0;
  int active_sessions = 0;
  int max_sessions = 0;
  int64_t sessions_total = 0;  ///< admitted since start
  std::vector<SessionStats> sessions;
};

class SessionManager {
 public:
  explicit SessionManager(std::shared_ptr<const ServerResources> resources);
  ~SessionManager();
  SessionManager(const SessionManager&) = delete;
  SessionManager& operator=(const SessionManager&) = delete;

  /// A new threaded session. RESOURCE_EXHAUSTED when max_sessions are live,
  /// UNAVAILABLE after ShutdownAll.
  Result<std::shared_ptr<Session>> Admit();
  /// The transport is done with `session`: the reaper joins its worker and
  /// removes it from the registry.
  void Release(std::shared_ptr<Session> session);

  /// Refuses new sessions and ends every live one with `status` (no drain).
  void ShutdownAll(const Status& status);
  /// Waits until no session is registered; false at the deadline.
  bool WaitIdle(std::chrono::steady_clock::time_point deadline);

  ServerStatusSnapshot Snapshot() const;
  const ServerResources& resources() const { return *resources_; }

 private:
  void ReaperMain();

  const std::shared_ptr<const ServerResources> resources_;
  const std::chrono::steady_clock::time_point started_;
  mutable std::mutex mu_;
  std::condition_variable cv_;       ///< reaper wake-up
  std::condition_variable idle_cv_;  ///< registry shrank
  std::map<std::string, std::shared_ptr<Session>> sessions_;
  std::deque<std::shared_ptr<Session>> released_;
  int64_t total_ = 0;
  bool shutting_down_ = false;
  bool stop_reaper_ = false;
  uint32_t id_salt_ = 0;
  std::thread reaper_;
};

}  // namespace nerfvins::service
