// The gRPC service nerfvins.v1.Localization (callback API). It only converts
// protobuf <-> library types and library Status <-> grpc::Status; sessions,
// queues and the estimator live in session.h / session_pipeline.h.
//
//   Localize     one LocalizeReactor per stream: a Session (session.h) is its
//                state machine; the reactor reads while the session accepts
//                input (pausing = HTTP/2 backpressure), writes the session's
//                responses one at a time, and finishes with the session's status.
//   ListPlugins  the plugin host's scan (loadable plugins)
//   ListMaps     the maps directory's scan
//   GetStatus    the session registry snapshot
// Every call checks the bearer token first (UNAUTHENTICATED).
#pragma once

#include <memory>

#include "nerfvins/v1/localization.grpc.pb.h"
#include "server/service/auth.h"
#include "server/service/session_manager.h"

namespace nerfvins::service {

/// library Status -> grpc::Status (the codes are equal by construction).
grpc::Status ToGrpcStatus(const Status& status);

class LocalizationService final : public nerfvins::v1::Localization::CallbackService {
 public:
  LocalizationService(SessionManager* sessions, TokenAuthenticator auth);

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
  Status Authenticate(grpc::CallbackServerContext* context) const;

  SessionManager* sessions_;
  TokenAuthenticator auth_;
};

}  // namespace nerfvins::service
