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
  watchdog_ = std::thread(&SessionManager::WatchdogMain, this);
}

void SessionManager::SetFullCallback(std::function<void(bool full)> callback) {
  std::lock_guard<std::mutex> lk(mu_);
  full_callback_ = std::move(callback);
}

void SessionManager::WatchdogMain() {
  std::unique_lock<std::mutex> lk(mu_);
  while (!stop_reaper_) {
    cv_.wait_for(lk, std::chrono::milliseconds(100));
    if (stop_reaper_) return;
    std::vector<std::shared_ptr<Session>> live;
    for (auto& [id, s] : sessions_) live.push_back(s);
    lk.unlock();
    const auto now = Session::Clock::now();
    for (auto& s : live) s->CheckTimeouts(now);
    live.clear();
    lk.lock();
  }
}

SessionManager::~SessionManager() {
  ShutdownAll(UnavailableError("server shutting down"));
  {
    std::lock_guard<std::mutex> lk(mu_);
    stop_reaper_ = true;
  }
  cv_.notify_all();
  reaper_.join();
  watchdog_.join();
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

Result<std::shared_ptr<Session>> SessionManager::Admit(const std::string& peer_address,
                                                       const std::string& token) {
  std::function<void(bool)> notify;
  std::shared_ptr<Session> s;
  {
    std::lock_guard<std::mutex> lk(mu_);
    if (shutting_down_) return UnavailableError("server shutting down");
    const ServerOptions& o = resources_->options;
    const int cap = o.max_sessions;
    if (static_cast<int>(sessions_.size()) >= cap) {
      return ResourceExhaustedError("session cap reached: " + std::to_string(sessions_.size()) +
                                    " of " + std::to_string(cap) +
                                    " sessions are active (max_sessions); try again later");
    }
    Owner owner;
    owner.peer = peer_address;
    owner.has_token = !token.empty();
    owner.token_hash = std::hash<std::string>()(token);
    const int peer_cap = o.limits.max_sessions_per_peer;
    if (peer_cap > 0 && !owner.peer.empty() && per_peer_[owner.peer] >= peer_cap) {
      return ResourceExhaustedError(
          "this client address already has " + std::to_string(per_peer_[owner.peer]) +
          " sessions (limits.max_sessions_per_peer = " + std::to_string(peer_cap) +
          "); try again later");
    }
    const int token_cap = o.limits.max_sessions_per_token;
    if (token_cap > 0 && owner.has_token && per_token_[owner.token_hash] >= token_cap) {
      return ResourceExhaustedError(
          "this token already has " + std::to_string(per_token_[owner.token_hash]) +
          " sessions (limits.max_sessions_per_token = " + std::to_string(token_cap) +
          "); try again later");
    }
    ++total_;
    char id[32];
    std::snprintf(id, sizeof(id), "s%lld-%04x", static_cast<long long>(total_), id_salt_);
    s = std::make_shared<Session>(id, resources_, SessionLimitsFrom(o), /*threaded=*/true);
    sessions_[s->id()] = s;
    if (!owner.peer.empty()) ++per_peer_[owner.peer];
    if (owner.has_token) ++per_token_[owner.token_hash];
    owners_[s->id()] = owner;
    if (!full_ && static_cast<int>(sessions_.size()) >= cap) {
      full_ = true;
      notify = full_callback_;
    }
  }
  if (notify) notify(true);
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
      auto ow = owners_.find(s->id());
      if (ow != owners_.end()) {
        if (!ow->second.peer.empty() && --per_peer_[ow->second.peer] <= 0)
          per_peer_.erase(ow->second.peer);
        if (ow->second.has_token && --per_token_[ow->second.token_hash] <= 0)
          per_token_.erase(ow->second.token_hash);
        owners_.erase(ow);
      }
      std::function<void(bool)> notify;
      if (full_ && static_cast<int>(sessions_.size()) < resources_->options.max_sessions) {
        full_ = false;
        notify = full_callback_;
      }
      lk.unlock();
      s.reset();  // frees the estimator and the plugin instances
      if (notify) notify(false);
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
