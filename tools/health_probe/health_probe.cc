#include "tools/health_probe/health_probe.h"

#include <grpcpp/grpcpp.h>

#include <chrono>
#include <cmath>
#include <fstream>
#include <sstream>

#include "grpc/health/v1/health.grpc.pb.h"

namespace nerfvins::health_probe {

namespace hv1 = ::grpc::health::v1;

Status HealthProbeOptions::Validate() const {
  if (address.empty()) return InvalidArgumentError("address must not be empty");
  if (!std::isfinite(timeout_s) || timeout_s <= 0 || timeout_s > 3600) {
    std::ostringstream os;
    os << "timeout_s must be in (0, 3600], got " << timeout_s;
    return InvalidArgumentError(os.str());
  }
  if (!tls && (!ca_file.empty() || !tls_server_name.empty())) {
    return InvalidArgumentError("ca_file / tls_server_name are given but tls is off");
  }
  return Status::Ok();
}

const char* ServingStatusName(ServingStatus status) {
  switch (status) {
    case ServingStatus::kUnknown:
      return "UNKNOWN";
    case ServingStatus::kServing:
      return "SERVING";
    case ServingStatus::kNotServing:
      return "NOT_SERVING";
    case ServingStatus::kServiceUnknown:
      return "SERVICE_UNKNOWN";
  }
  return "UNKNOWN";
}

namespace {

Result<std::string> ReadFile(const std::string& path, const std::string& what) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return NotFoundError(what + ": cannot read '" + path + "'");
  std::ostringstream os;
  os << in.rdbuf();
  return os.str();
}

}  // namespace

Result<HealthProbeResult> RunHealthProbe(const HealthProbeOptions& options) {
  NV_RETURN_IF_ERROR(options.Validate());
  std::shared_ptr<grpc::ChannelCredentials> creds;
  grpc::ChannelArguments args;
  if (options.tls) {
    grpc::SslCredentialsOptions ssl;
    if (!options.ca_file.empty()) {
      NV_ASSIGN_OR_RETURN(ssl.pem_root_certs, ReadFile(options.ca_file, "ca_file"));
    }
    creds = grpc::SslCredentials(ssl);
    if (!options.tls_server_name.empty()) {
      args.SetSslTargetNameOverride(options.tls_server_name);
    }
  } else {
    creds = grpc::InsecureChannelCredentials();
  }
  // A probe must not hang on a dead address: no retries, a deadline on
  // everything, and a fresh channel (no shared subchannel pool).
  args.SetInt(GRPC_ARG_ENABLE_RETRIES, 0);
  args.SetInt(GRPC_ARG_USE_LOCAL_SUBCHANNEL_POOL, 1);
  std::shared_ptr<grpc::Channel> channel = grpc::CreateCustomChannel(options.address, creds, args);
  std::unique_ptr<hv1::Health::Stub> stub = hv1::Health::NewStub(channel);

  const auto t0 = std::chrono::steady_clock::now();
  grpc::ClientContext context;
  // gRPC deadlines are on the system clock.
  context.set_deadline(
      std::chrono::system_clock::now() +
      std::chrono::microseconds(static_cast<int64_t>(std::llround(options.timeout_s * 1e6))));
  context.set_wait_for_ready(options.wait_for_ready);
  hv1::HealthCheckRequest request;
  request.set_service(options.service);
  hv1::HealthCheckResponse response;
  const grpc::Status s = stub->Check(&context, request, &response);
  HealthProbeResult result;
  result.elapsed_ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  if (!s.ok()) {
    std::ostringstream os;
    os << "health check of " << options.address << " (service '" << options.service
       << "') failed after " << static_cast<int>(result.elapsed_ms) << " ms: " << s.error_message();
    if (!s.error_details().empty()) os << " (" << s.error_details() << ")";
    return Status(static_cast<StatusCode>(static_cast<int>(s.error_code())), os.str());
  }
  switch (response.status()) {
    case hv1::HealthCheckResponse::SERVING:
      result.status = ServingStatus::kServing;
      break;
    case hv1::HealthCheckResponse::NOT_SERVING:
      result.status = ServingStatus::kNotServing;
      break;
    case hv1::HealthCheckResponse::SERVICE_UNKNOWN:
      result.status = ServingStatus::kServiceUnknown;
      break;
    default:
      result.status = ServingStatus::kUnknown;
      break;
  }
  return result;
}

}  // namespace nerfvins::health_probe
