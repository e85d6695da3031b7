// LocalizationServer: the gRPC server of nerfvins-server. Builds the server
// from prepared ServerResources (session_factory.h): listening address, TLS,
// message size and keepalive limits, the Localization service, the standard
// grpc.health.v1 health service and server reflection.
//
// Shutdown(): the health service turns NOT_SERVING, new streams are refused
// with UNAVAILABLE, every open stream ends with UNAVAILABLE ("server shutting
// down") after the poses already queued for it have been written (a client
// that reads gets every pose the server computed), the server stops accepting
// and waits for calls up to shutdown_deadline_s (then cancels them), and the
// session workers are joined.
//
// Transport security (issue 17, finding 5): TLS unless the config says
// `insecure: true` (or listens on loopback only); a plaintext server warns
// loudly at start, twice as loudly when it also accepts tokens. With
// limits.not_serving_when_full, health turns NOT_SERVING while every session
// slot is taken.
#pragma once

#include <memory>
#include <string>

#include "nerfvins/sdk/status.h"
#include "server/service/session_factory.h"
#include "server/service/session_manager.h"

namespace grpc {
class Server;
}

namespace nerfvins::service {

class LocalizationService;

/// Loads tls.cert_file and tls.key_file as PEM (the certificate chain and the
/// private key) and checks that the key belongs to the first certificate.
/// OK when TLS is off. Errors name the key (tls.cert_file / tls.key_file) and
/// what is wrong (unreadable, not PEM, mismatched key).
Status CheckTlsFiles(const TlsOptions& tls);

class LocalizationServer {
 public:
  /// Binds and starts. UNAVAILABLE when the address cannot be bound (in use,
  /// bad host); errors name the `listen` key and address.
  static Result<std::unique_ptr<LocalizationServer>> Start(
      std::shared_ptr<const ServerResources> resources);
  ~LocalizationServer();

  /// The port actually bound (useful with listen port 0).
  int port() const { return port_; }
  /// host:port with the bound port.
  std::string address() const;
  bool tls() const;

  /// Graceful shutdown (see the file comment). Idempotent.
  void Shutdown();
  /// Blocks until the server has shut down.
  void Wait();

  SessionManager& sessions() { return *sessions_; }

 private:
  LocalizationServer() = default;

  std::shared_ptr<const ServerResources> resources_;
  std::unique_ptr<SessionManager> sessions_;
  std::unique_ptr<LocalizationService> service_;
  std::unique_ptr<grpc::Server> server_;
  int port_ = 0;
  bool shut_down_ = false;
};

}  // namespace nerfvins::service
