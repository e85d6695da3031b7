#include "server/service/session_manager.h"

#include <spdlog/spdlog.h>

#include <cstdio>
#include <random>

namespace nerfvins::service {

SessionManager::SessionManager(std::shared_ptr<const ServerResources> resources)
    : resources_(std::move(resources)), started_(std::chrono::steady_clock::now()) {
  std::random_device rd;
  id_salt_ = rd() & 0xffffu;
  reaper_ = std::thread(&SessionManager::ReaperMain, this);
}

SessionManager::~SessionManager() {
  ShutdownAll(UnavailableError("server shutting down"));
  {
    std::lock_guard<std::mutex> lk(mu_);
    stop_reaper_ = true;
  }
  cv_.notify_all();
  reaper_.join();
  // Sessions never released by a transport (e.g. a server that failed to
  // start): join them here.
  std::map<std::string, std::shared_ptr<Session>> left;
  {
    std::lock_guard<std::mutex> lk(mu_);
    left.swap(sessions_);
  }
  for (auto& [id, s] : left) {
    s->Detach();
    s->Join();
  }
}

Result<std::shared_ptr<Session>> SessionManager::Admit() {
  std::lock_guard<std::mutex> lk(mu_);
  if (shutting_down_) return UnavailableError("server shutting down");
  const int cap = resources_->options.max_sessions;
  if (static_cast<int>(sessions_.size()) >= cap) {
    return ResourceExhaustedError("session cap reached: " + std::to_string(sessions_.size()) +
                                  " of " + std::to_string(cap) +
                                  " sessions are active (max_sessions); try again later");
  }
  ++total_;
  char id[32];
  std::snprintf(id, sizeof(id), "s%lld-%04x", static_cast<long long>(total_), id_salt_);
  SessionLimits limits;
  limits.frame_queue = resources_->options.queues.frames;
  limits.imu_queue = resources_->options.queues.imu_samples;
  limits.response_queue = resources_->options.queues.responses;
  auto s = std::make_shared<Session>(id, resources_, limits, /*threaded=*/true);
  sessions_[s->id()] = s;
  return s;
}

void SessionManager::Release(std::shared_ptr<Session> session) {
  if (!session) return;
  session->Cancel("stream finished");  // no-op when it already ended
  session->Detach();
  {
    std::lock_guard<std::mutex> lk(mu_);
    released_.push_back(std::move(session));
  }
  cv_.notify_all();
}

void SessionManager::ReaperMain() {
  std::unique_lock<std::mutex> lk(mu_);
  while (true) {
    cv_.wait(lk, [&] { return stop_reaper_ || !released_.empty(); });
    while (!released_.empty()) {
      std::shared_ptr<Session> s = std::move(released_.front());
      released_.pop_front();
      lk.unlock();
      s->Join();
      lk.lock();
      sessions_.erase(s->id());
      lk.unlock();
      s.reset();  // frees the estimator and the plugin instances
      lk.lock();
      idle_cv_.notify_all();
    }
    if (stop_reaper_) return;
  }
}

void SessionManager::ShutdownAll(const Status& status) {
  std::vector<std::shared_ptr<Session>> live;
  {
    std::lock_guard<std::mutex> lk(mu_);
    shutting_down_ = true;
    for (auto& [id, s] : sessions_) live.push_back(s);
  }
  for (auto& s : live) s->Shutdown(status);
}

bool SessionManager::WaitIdle(std::chrono::steady_clock::time_point deadline) {
  std::unique_lock<std::mutex> lk(mu_);
  return idle_cv_.wait_until(lk, deadline, [&] { return sessions_.empty(); });
}

ServerStatusSnapshot SessionManager::Snapshot() const {
  ServerStatusSnapshot snap;
  std::vector<std::shared_ptr<Session>> live;
  {
    std::lock_guard<std::mutex> lk(mu_);
    for (const auto& [id, s] : sessions_) live.push_back(s);
    snap.sessions_total = total_;
  }
  snap.uptime_seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - started_).count();
  snap.active_sessions = static_cast<int>(live.size());
  snap.max_sessions = resources_->options.max_sessions;
  for (const auto& s : live) snap.sessions.push_back(s->Stats());
  return snap;
}

}  // namespace nerfvins::service
