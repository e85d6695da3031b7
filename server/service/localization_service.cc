#include "server/service/localization_service.h"

#include <spdlog/spdlog.h>

#include <optional>

#include "server/service/text.h"

namespace nerfvins::service {

namespace pb = ::nerfvins::v1;
using BidiReactor = grpc::ServerBidiReactor<pb::ClientMessage, pb::ServerMessage>;

grpc::Status ToGrpcStatus(const Status& status) {
  if (status.ok()) return grpc::Status::OK;
  return grpc::Status(static_cast<grpc::StatusCode>(static_cast<int>(status.code())),
                      status.message());
}

namespace {

// A stream refused before it started (auth, session cap, shutdown).
class RejectReactor final : public BidiReactor {
 public:
  explicit RejectReactor(const Status& status) { Finish(ToGrpcStatus(status)); }
  void OnDone() override { delete this; }
};

// One Localize stream. Owned by itself (self_) until OnDone, and by its
// session (as the transport) until the session is detached.
class LocalizeReactor final : public BidiReactor,
                              public SessionTransport,
                              public std::enable_shared_from_this<LocalizeReactor> {
 public:
  static BidiReactor* Start(grpc::CallbackServerContext* context, SessionManager* manager,
                            std::shared_ptr<Session> session, std::string peer) {
    auto r =
        std::shared_ptr<LocalizeReactor>(new LocalizeReactor(context, manager, std::move(session)));
    r->self_ = r;
    r->session_->Attach(r);
    spdlog::info("session {}: stream from {}", r->session_->id(), peer);
    r->StartRead(&r->read_msg_);
    return r.get();
  }

  // ---- gRPC reactions ----
  void OnReadDone(bool ok) override {
    if (!ok) {
      if (context_->IsCancelled()) {
        session_->Cancel("the client cancelled the stream or disconnected");
      } else {
        spdlog::debug("session {}: input closed", session_->id());
        session_->OnInputEnded();
      }
      return;
    }
    pb::ClientMessage msg = std::move(read_msg_);
    read_msg_.Clear();
    if (session_->OnMessage(std::move(msg)) == ReadAction::kContinue) OnResumeReading();
  }

  void OnWriteDone(bool ok) override {
    {
      std::lock_guard<std::mutex> lk(mu_);
      write_in_flight_ = false;
      if (!ok) drain_ = false;
    }
    if (!ok) session_->Cancel("a write failed: the client is gone");
    TryProgress();
  }

  void OnCancel() override { session_->Cancel("the client cancelled the stream or disconnected"); }

  void OnDone() override {
    std::shared_ptr<LocalizeReactor> keep = std::move(self_);
    spdlog::debug("session {}: stream done", session_->id());
    {
      std::lock_guard<std::mutex> lk(mu_);
      done_ = true;
    }
    session_->Detach();
    manager_->Release(session_);
  }

  // ---- SessionTransport ----
  void OnOutgoing() override { TryProgress(); }

  void OnResumeReading() override {
    {
      std::lock_guard<std::mutex> lk(mu_);
      if (finish_called_ || done_) return;
    }
    StartRead(&read_msg_);
  }

  void OnFinish(const Status& status, bool drain) override {
    bool cancel = false;
    {
      std::lock_guard<std::mutex> lk(mu_);
      if (finish_called_ || pending_finish_) return;
      // Without a drain nothing more is written; a write still in flight is
      // one the client is not reading (flow control holds it, and the status
      // could only follow it): cancel the stream rather than wait forever.
      // (Cancelled before pending_finish_ is set, so no Finish - and no
      // OnDone, which ends context_ - can happen before TryCancel.)
      cancel = !drain && write_in_flight_ && !done_;
    }
    if (cancel) {
      spdlog::info("session {}: cancelling the stream (a write is stuck: the client reads nothing)",
                   session_->id());
      context_->TryCancel();
    }
    {
      std::lock_guard<std::mutex> lk(mu_);
      if (finish_called_ || pending_finish_) return;
      pending_finish_ = ToGrpcStatus(status);
      drain_ = drain;
    }
    TryProgress();
  }

 private:
  LocalizeReactor(grpc::CallbackServerContext* context, SessionManager* manager,
                  std::shared_ptr<Session> session)
      : context_(context), manager_(manager), session_(std::move(session)) {}

  // Starts the next write, or the Finish once nothing (more) is to be written.
  void TryProgress() {
    enum { kNothing, kWrite, kFinish } action = kNothing;
    grpc::Status status;
    {
      std::lock_guard<std::mutex> lk(mu_);
      if (finish_called_ || done_ || write_in_flight_) return;
      const bool may_write = !pending_finish_ || drain_;
      if (may_write && session_->PopOutgoing(&write_msg_)) {
        write_in_flight_ = true;
        action = kWrite;
      } else if (pending_finish_) {
        finish_called_ = true;
        status = *pending_finish_;
        action = kFinish;
      }
    }
    if (action == kWrite) StartWrite(&write_msg_);
    if (action == kFinish) Finish(status);
  }

  grpc::CallbackServerContext* const context_;  ///< valid until OnDone
  SessionManager* const manager_;
  const std::shared_ptr<Session> session_;
  std::shared_ptr<LocalizeReactor> self_;
  std::mutex mu_;
  bool write_in_flight_ = false;
  bool finish_called_ = false;
  bool done_ = false;
  bool drain_ = true;
  std::optional<grpc::Status> pending_finish_;
  pb::ClientMessage read_msg_;
  pb::ServerMessage write_msg_;
};

const std::string* FindMetadata(const std::multimap<grpc::string_ref, grpc::string_ref>& md,
                                const char* key, std::string* storage) {
  auto it = md.find(key);
  if (it == md.end()) return nullptr;
  storage->assign(it->second.data(), it->second.size());
  return storage;
}

// Checks the token of a call from `peer` (rate limit first).
Status CheckCall(const TokenAuthenticator& auth, FailureLimiter& limiter, const std::string& peer,
                 const std::multimap<grpc::string_ref, grpc::string_ref>& md, std::string* token) {
  if (!auth.enabled()) return Status::Ok();
  NV_RETURN_IF_ERROR(limiter.Check(peer));
  std::string value;
  const std::string* v = FindMetadata(md, "authorization", &value);
  Status st = auth.Check(v);
  if (!st.ok()) {
    limiter.RecordFailure(peer);
    return st;
  }
  if (token && v) *token = v->substr(7);  // after "Bearer "
  return Status::Ok();
}

LogRateLimiter& AuthLogLimiter() {
  static LogRateLimiter limiter(10, 5.0);  // 10 lines, then one per 5 s
  return limiter;
}

class AuthInterceptor final : public grpc::experimental::Interceptor {
 public:
  AuthInterceptor(grpc::experimental::ServerRpcInfo* info, const TokenAuthenticator* auth,
                  FailureLimiter* limiter)
      : info_(info), auth_(auth), limiter_(limiter) {}

  void Intercept(grpc::experimental::InterceptorBatchMethods* methods) override {
    using grpc::experimental::InterceptionHookPoints;
    if (methods->QueryInterceptionHookPoint(InterceptionHookPoints::POST_RECV_INITIAL_METADATA)) {
      const std::string peer = PeerAddress(info_->server_context()->peer());
      refusal_ = CheckCall(*auth_, *limiter_, peer, *methods->GetRecvInitialMetadata(), nullptr);
      if (!refusal_.ok()) {
        LogAuthRefusal(std::string("a call to ") + info_->method(), peer, refusal_);
        info_->server_context()->TryCancel();
      }
    }
    if (!refusal_.ok() &&
        methods->QueryInterceptionHookPoint(InterceptionHookPoints::PRE_SEND_STATUS)) {
      methods->ModifySendStatus(ToGrpcStatus(refusal_));
    }
    methods->Proceed();
  }

 private:
  grpc::experimental::ServerRpcInfo* info_;
  const TokenAuthenticator* auth_;
  FailureLimiter* limiter_;
  Status refusal_;
};

class AuthInterceptorFactory final : public grpc::experimental::ServerInterceptorFactoryInterface {
 public:
  AuthInterceptorFactory(std::shared_ptr<const TokenAuthenticator> auth,
                         std::shared_ptr<FailureLimiter> limiter, bool public_health,
                         bool public_reflection)
      : auth_(std::move(auth)),
        limiter_(std::move(limiter)),
        public_health_(public_health),
        public_reflection_(public_reflection) {}

  grpc::experimental::Interceptor* CreateServerInterceptor(
      grpc::experimental::ServerRpcInfo* info) override {
    if (!auth_->enabled()) return nullptr;
    const std::string method = info->method() ? info->method() : "";
    auto starts = [&](const char* prefix) { return method.rfind(prefix, 0) == 0; };
    // The Localization service checks its own calls (with precise messages).
    if (starts("/nerfvins.v1.Localization/")) return nullptr;
    if (public_health_ && starts("/grpc.health.v1.Health/")) return nullptr;
    if (public_reflection_ && starts("/grpc.reflection.")) return nullptr;
    return new AuthInterceptor(info, auth_.get(), limiter_.get());
  }

 private:
  std::shared_ptr<const TokenAuthenticator> auth_;
  std::shared_ptr<FailureLimiter> limiter_;
  const bool public_health_;
  const bool public_reflection_;
};

}  // namespace

void LogAuthRefusal(const std::string& what, const std::string& peer, const Status& status) {
  int64_t suppressed = 0;
  if (!AuthLogLimiter().Allow(&suppressed)) return;
  spdlog::warn("refused {} from {}: {}{}", what, SanitizeText(peer), status.message(),
               suppressed > 0
                   ? " (" + std::to_string(suppressed) + " refusals not logged since the last line)"
                   : std::string());
}

std::unique_ptr<grpc::experimental::ServerInterceptorFactoryInterface> MakeAuthInterceptorFactory(
    std::shared_ptr<const TokenAuthenticator> auth, std::shared_ptr<FailureLimiter> limiter,
    bool public_health, bool public_reflection) {
  return std::make_unique<AuthInterceptorFactory>(std::move(auth), std::move(limiter),
                                                  public_health, public_reflection);
}

LocalizationService::LocalizationService(SessionManager* sessions,
                                         std::shared_ptr<const TokenAuthenticator> auth,
                                         std::shared_ptr<FailureLimiter> limiter)
    : sessions_(sessions),
      auth_(std::move(auth)),
      limiter_(std::move(limiter)),
      plugins_(sessions->resources().plugin_host->ListPlugins()) {}

Status LocalizationService::Authenticate(grpc::CallbackServerContext* context,
                                         std::string* token) const {
  const std::string peer = PeerAddress(context->peer());
  Status st = CheckCall(*auth_, *limiter_, peer, context->client_metadata(), token);
  if (!st.ok()) LogAuthRefusal("a call", peer, st);
  return st;
}

BidiReactor* LocalizationService::Localize(grpc::CallbackServerContext* context) {
  std::string token;
  Status auth = Authenticate(context, &token);
  if (!auth.ok()) return new RejectReactor(auth);
  Result<std::shared_ptr<Session>> s = sessions_->Admit(PeerAddress(context->peer()), token);
  if (!s.ok()) {
    LogAuthRefusal("a stream", context->peer(), s.status());
    return new RejectReactor(s.status());
  }
  return LocalizeReactor::Start(context, sessions_, std::move(*s), context->peer());
}

grpc::ServerUnaryReactor* LocalizationService::ListPlugins(grpc::CallbackServerContext* context,
                                                           const pb::ListPluginsRequest*,
                                                           pb::ListPluginsResponse* response) {
  grpc::ServerUnaryReactor* r = context->DefaultReactor();
  Status auth = Authenticate(context);
  if (!auth.ok()) {
    r->Finish(ToGrpcStatus(auth));
    return r;
  }
  for (const PluginInfo& p : plugins_.plugins) {
    pb::PluginInfo* out = response->add_plugins();
    out->set_name(p.name);
    out->set_kind(PluginKindName(p.kind));
    out->set_version(p.version);
    out->set_abi_major(p.abi_major);
    out->set_abi_minor(p.abi_minor);
    out->set_description(p.description);
    out->set_path(p.path);
  }
  r->Finish(grpc::Status::OK);
  return r;
}

grpc::ServerUnaryReactor* LocalizationService::ListMaps(grpc::CallbackServerContext* context,
                                                        const pb::ListMapsRequest*,
                                                        pb::ListMapsResponse* response) {
  grpc::ServerUnaryReactor* r = context->DefaultReactor();
  Status auth = Authenticate(context);
  if (!auth.ok()) {
    r->Finish(ToGrpcStatus(auth));
    return r;
  }
  const MapScan scan = sessions_->resources().maps->Scan();
  for (const std::string& p : scan.problems) spdlog::warn("ListMaps: {}", p);
  for (const MapEntry& m : scan.maps) {
    pb::MapInfo* out = response->add_maps();
    out->set_id(m.id);
    out->set_renderer_plugin(m.renderer);
    out->set_descriptor_plugin(m.descriptor);
    out->set_num_keyframes(m.num_keyframes);
    out->set_description(m.description);
  }
  r->Finish(grpc::Status::OK);
  return r;
}

grpc::ServerUnaryReactor* LocalizationService::GetStatus(grpc::CallbackServerContext* context,
                                                         const pb::GetStatusRequest*,
                                                         pb::GetStatusResponse* response) {
  grpc::ServerUnaryReactor* r = context->DefaultReactor();
  Status auth = Authenticate(context);
  if (!auth.ok()) {
    r->Finish(ToGrpcStatus(auth));
    return r;
  }
  const ServerStatusSnapshot snap = sessions_->Snapshot();
  response->set_server_version(NERFVINS_VERSION);
  response->set_uptime_seconds(snap.uptime_seconds);
  response->set_active_sessions(snap.active_sessions);
  response->set_max_sessions(snap.max_sessions);
  response->set_sessions_total(snap.sessions_total);
  for (const SessionStats& s : snap.sessions) {
    pb::SessionStatus* out = response->add_sessions();
    out->set_session_id(s.id);
    out->set_client_name(s.client_name);
    out->set_map_id(s.map_id);
    out->set_frame_queue_depth(s.frame_queue_depth);
    out->set_imu_queue_depth(s.imu_queue_depth);
    out->set_frames_processed(s.frames_processed);
    out->set_frames_dropped(s.frames_dropped);
    out->set_cpu_seconds(s.cpu_seconds);
    out->set_age_seconds(s.age_seconds);
  }
  r->Finish(grpc::Status::OK);
  return r;
}

}  // namespace nerfvins::service
