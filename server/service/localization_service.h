// The gRPC service nerfvins.v1.Localization (callback API). It only converts
// protobuf <-> library types and library Status <-> grpc::Status; sessions,
// queues and the estimator live in session.h / session_pipeline.h.
//
//   Localize     one LocalizeReactor per stream: a Session (session.h) is its
//                state machine; the reactor reads while the session accepts
//                input (pausing = HTTP/2 backpressure), writes the session's
//                responses one at a time, and finishes with the session's status.
//   ListPlugins  the plugin host's scan, made once at start (cached: loading
//                every plugin per call cost ~16 ms and was a free DoS lever)
//   ListMaps     the maps directory's scan
//   GetStatus    the session registry snapshot
// Every call checks the bearer token first (UNAUTHENTICATED); a peer address
// with too many failed checks is refused with RESOURCE_EXHAUSTED before its
// token is looked at (FailureLimiter). Refusals are logged rate-limited.
//
// The other services of the server (grpc.health.v1, server reflection) are
// guarded by MakeAuthInterceptorFactory: with auth on, a call without a valid
// token is cancelled before the service answers, except health when
// auth.public_health and reflection when auth.public_reflection.
#pragma once

#include <grpcpp/support/server_interceptor.h>

#include <memory>

#include "nerfvins/v1/localization.grpc.pb.h"
#include "server/service/auth.h"
#include "server/service/session_manager.h"

namespace nerfvins::service {

/// library Status -> grpc::Status (the codes are equal by construction).
grpc::Status ToGrpcStatus(const Status& status);

class LocalizationService final : public nerfvins::v1::Localization::CallbackService {
 public:
  LocalizationService(SessionManager* sessions, std::shared_ptr<const TokenAuthenticator> auth,
                      std::shared_ptr<FailureLimiter> limiter);

  grpc::ServerBidiReactor<nerfvins::v1::ClientMessage, nerfvins::v1::ServerMessage>* Localize(
      grpc::CallbackServerContext* context) override;
  grpc::ServerUnaryReactor* ListPlugins(grpc::CallbackServerContext* context,
                                        const nerfvins::v1::ListPluginsRequest* request,
                                        nerfvins::v1::ListPluginsResponse* response) override;
  grpc::ServerUnaryReactor* ListMaps(grpc::CallbackServerContext* context,
                                     const nerfvins::v1::ListMapsRequest* request,
                                     nerfvins::v1::ListMapsResponse* response) override;
  grpc::ServerUnaryReactor* GetStatus(grpc::CallbackServerContext* context,
                                      const nerfvins::v1::GetStatusRequest* request,
                                      nerfvins::v1::GetStatusResponse* response) override;

 private:
  /// OK or the refusal; `token` (if not null) receives the bearer token.
  Status Authenticate(grpc::CallbackServerContext* context, std::string* token = nullptr) const;

  SessionManager* sessions_;
  std::shared_ptr<const TokenAuthenticator> auth_;
  std::shared_ptr<FailureLimiter> limiter_;
  PluginListing plugins_;  ///< cached at construction
};

/// The interceptor factory guarding every method outside
/// nerfvins.v1.Localization (see the file comment).
std::unique_ptr<grpc::experimental::ServerInterceptorFactoryInterface> MakeAuthInterceptorFactory(
    std::shared_ptr<const TokenAuthenticator> auth, std::shared_ptr<FailureLimiter> limiter,
    bool public_health, bool public_reflection);

/// Logs an authentication refusal, rate-limited (a flood of wrong tokens
/// writes a few lines and a count, not one line per attempt).
void LogAuthRefusal(const std::string& what, const std::string& peer, const Status& status);

}  // namespace nerfvins::service
