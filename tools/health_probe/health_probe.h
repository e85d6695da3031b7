// RunHealthProbe: one grpc.health.v1.Health/Check call against a server
// (nerfvins-server registers the standard health service: "" and
// "nerfvins.v1.Localization" are SERVING while it runs, NOT_SERVING once it
// is shutting down). nerfvins-health-probe (main.cc) wraps it for the Docker
// HEALTHCHECK: exit 0 only for SERVING.
//
// The health service is not behind the server's bearer-token auth, so the
// probe sends no token. TLS: when the server listens with TLS, pass
// tls = true (and the CA that signed its certificate).
#pragma once

#include <string>

#include "nerfvins/sdk/status.h"

namespace nerfvins::health_probe {

struct HealthProbeOptions {
  /// host:port of the server (any gRPC target URI works, e.g. "dns:host:port").
  std::string address = "127.0.0.1:50051";
  /// Service to ask about; "" = the server as a whole.
  std::string service;
  /// Deadline of the whole call (connection included), s. (0, 3600].
  double timeout_s = 3.0;
  /// Connect with TLS instead of plaintext.
  bool tls = false;
  /// PEM root certificates for TLS; "" = the system roots.
  std::string ca_file;
  /// TLS: the name the server's certificate must carry when it differs from
  /// the host in `address` (e.g. probing 127.0.0.1 for a cert issued to
  /// "nerfvins"). "" = the host of `address`.
  std::string tls_server_name;
  /// Wait (until the deadline) for a connection instead of failing at once
  /// with UNAVAILABLE when nothing accepts it (a server still starting).
  bool wait_for_ready = false;

  /// Messages name the option and the rule ("timeout_s must be > 0, got -1").
  Status Validate() const;
};

/// grpc.health.v1.HealthCheckResponse.ServingStatus.
enum class ServingStatus { kUnknown = 0, kServing = 1, kNotServing = 2, kServiceUnknown = 3 };

/// "SERVING", "NOT_SERVING", "UNKNOWN", "SERVICE_UNKNOWN".
const char* ServingStatusName(ServingStatus status);

struct HealthProbeResult {
  ServingStatus status = ServingStatus::kUnknown;
  double elapsed_ms = 0;  ///< wall time of the call, connection included
};

/// One Check call. A failed call returns its gRPC code (UNAVAILABLE: nothing
/// listens or TLS failed; DEADLINE_EXCEEDED; NOT_FOUND: the server does not
/// know `service`; UNIMPLEMENTED: no health service) with a message naming
/// the address and service. An unreadable ca_file is NOT_FOUND naming it.
Result<HealthProbeResult> RunHealthProbe(const HealthProbeOptions& options);

}  // namespace nerfvins::health_probe
