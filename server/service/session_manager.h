// The registry of live sessions: admission (session cap, per-peer and
// per-token caps, shutdown), ids, the GetStatus snapshot, a reaper thread that
// joins the worker of every finished session, so a session's resources are
// freed as soon as its stream is done (a disconnected client's session is gone
// within the time its worker needs to finish the current estimator call), and
// a watchdog thread that applies the sessions' time limits
// (Session::CheckTimeouts, every 100 ms): a stream that never sends its
// SessionOpen, or goes idle, loses its slot.
#pragma once

#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <functional>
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

  /// A new threaded session for a client at `peer_address` (the IP, without
  /// the port) with `token` ("" = none). RESOURCE_EXHAUSTED when max_sessions
  /// are live, or the peer's (limits.max_sessions_per_peer) or the token's
  /// (limits.max_sessions_per_token) sessions are; UNAVAILABLE after
  /// ShutdownAll.
  Result<std::shared_ptr<Session>> Admit(const std::string& peer_address = "",
                                         const std::string& token = "");
  /// Called (outside any lock) with true when the last free slot is taken
  /// and with false when one is free again (health: limits.not_serving_when_full).
  void SetFullCallback(std::function<void(bool full)> callback);
  /// The transport is done with `session`: the reaper joins its worker and
  /// removes it from the registry.
  void Release(std::shared_ptr<Session> session);

  /// Refuses new sessions and ends every live one with `status` (after its
  /// queued responses: Session::Shutdown).
  void ShutdownAll(const Status& status);
  /// Waits until no session is registered; false at the deadline.
  bool WaitIdle(std::chrono::steady_clock::time_point deadline);

  ServerStatusSnapshot Snapshot() const;
  const ServerResources& resources() const { return *resources_; }

 private:
  void ReaperMain();
  void WatchdogMain();
  struct Owner {
    std::string peer;
    size_t token_hash = 0;
    bool has_token = false;
  };

  const std::shared_ptr<const ServerResources> resources_;
  const std::chrono::steady_clock::time_point started_;
  mutable std::mutex mu_;
  std::condition_variable cv_;       ///< reaper wake-up
  std::condition_variable idle_cv_;  ///< registry shrank
  std::map<std::string, std::shared_ptr<Session>> sessions_;
  std::map<std::string, Owner> owners_;  ///< by session id
  std::map<std::string, int> per_peer_;
  std::map<size_t, int> per_token_;
  std::function<void(bool)> full_callback_;
  bool full_ = false;
  std::deque<std::shared_ptr<Session>> released_;
  int64_t total_ = 0;
  bool shutting_down_ = false;
  bool stop_reaper_ = false;
  uint32_t id_salt_ = 0;
  std::thread reaper_;
  std::thread watchdog_;
};

}  // namespace nerfvins::service
