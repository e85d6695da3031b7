#include "server/service/server.h"

#include <grpcpp/ext/proto_server_reflection_plugin.h>
#include <grpcpp/grpcpp.h>
#include <grpcpp/health_check_service_interface.h>
#include <openssl/bio.h>
#include <openssl/err.h>
#include <openssl/pem.h>
#include <openssl/x509.h>
#include <spdlog/spdlog.h>

#include <chrono>
#include <fstream>
#include <mutex>
#include <sstream>

#include "server/service/localization_service.h"

namespace nerfvins::service {

namespace {

Result<std::string> ReadFile(const std::string& path, const std::string& key) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return NotFoundError(key + ": cannot read '" + path + "'");
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

int Ms(double s) { return static_cast<int>(std::min(s * 1000.0, 2.0e9)); }

std::string OpenSslError() {
  const unsigned long e = ERR_get_error();
  ERR_clear_error();
  if (e == 0) return "no PEM data";
  char buf[256];
  ERR_error_string_n(e, buf, sizeof(buf));
  return buf;
}

}  // namespace

Status CheckTlsFiles(const TlsOptions& tls) {
  if (!tls.enabled()) return Status::Ok();
  NV_ASSIGN_OR_RETURN(std::string cert_pem, ReadFile(tls.cert_file, "tls.cert_file"));
  NV_ASSIGN_OR_RETURN(std::string key_pem, ReadFile(tls.key_file, "tls.key_file"));
  ERR_clear_error();
  BIO* cb = BIO_new_mem_buf(cert_pem.data(), static_cast<int>(cert_pem.size()));
  X509* cert = cb ? PEM_read_bio_X509(cb, nullptr, nullptr, nullptr) : nullptr;
  BIO_free(cb);
  if (!cert)
    return InvalidArgumentError("tls.cert_file: '" + tls.cert_file +
                                "' holds no PEM certificate (" + OpenSslError() + ")");
  BIO* kb = BIO_new_mem_buf(key_pem.data(), static_cast<int>(key_pem.size()));
  EVP_PKEY* key = kb ? PEM_read_bio_PrivateKey(kb, nullptr, nullptr, nullptr) : nullptr;
  BIO_free(kb);
  if (!key) {
    X509_free(cert);
    return InvalidArgumentError("tls.key_file: '" + tls.key_file +
                                "' holds no PEM private key (or it is encrypted) (" +
                                OpenSslError() + ")");
  }
  const bool match = X509_check_private_key(cert, key) == 1;
  ERR_clear_error();
  EVP_PKEY_free(key);
  X509_free(cert);
  if (!match)
    return InvalidArgumentError("tls.key_file: '" + tls.key_file +
                                "' is not the private key of the certificate in tls.cert_file '" +
                                tls.cert_file + "'");
  return Status::Ok();
}

LocalizationServer::~LocalizationServer() { Shutdown(); }

std::string LocalizationServer::address() const {
  const std::string& listen = resources_->options.listen;
  return listen.substr(0, listen.rfind(':')) + ":" + std::to_string(port_);
}

bool LocalizationServer::tls() const { return resources_->options.tls.enabled(); }

Result<std::unique_ptr<LocalizationServer>> LocalizationServer::Start(
    std::shared_ptr<const ServerResources> resources) {
  static std::once_flag once;
  std::call_once(once, [] {
    grpc::EnableDefaultHealthCheckService(true);
    grpc::reflection::InitProtoReflectionServerBuilderPlugin();
  });
  const ServerOptions& o = resources->options;
  std::unique_ptr<LocalizationServer> srv(new LocalizationServer());
  srv->resources_ = resources;
  srv->sessions_ = std::make_unique<SessionManager>(resources);
  auto auth = std::make_shared<const TokenAuthenticator>(resources->tokens);
  auto limiter = std::make_shared<FailureLimiter>(o.auth.max_failures_per_minute);
  srv->service_ = std::make_unique<LocalizationService>(srv->sessions_.get(), auth, limiter);

  std::shared_ptr<grpc::ServerCredentials> creds;
  if (o.tls.enabled()) {
    NV_RETURN_IF_ERROR(CheckTlsFiles(o.tls));
    NV_ASSIGN_OR_RETURN(std::string cert, ReadFile(o.tls.cert_file, "tls.cert_file"));
    NV_ASSIGN_OR_RETURN(std::string key, ReadFile(o.tls.key_file, "tls.key_file"));
    grpc::SslServerCredentialsOptions ssl;
    ssl.pem_key_cert_pairs.push_back({key, cert});
    creds = grpc::SslServerCredentials(ssl);
  } else {
    creds = grpc::InsecureServerCredentials();
  }
  grpc::ServerBuilder builder;
  builder.AddListeningPort(o.listen, creds, &srv->port_);
  builder.RegisterService(srv->service_.get());
  builder.SetMaxReceiveMessageSize(o.max_message_bytes);
  builder.SetMaxSendMessageSize(o.max_message_bytes);
  builder.AddChannelArgument(GRPC_ARG_KEEPALIVE_TIME_MS, Ms(o.keepalive.time_s));
  builder.AddChannelArgument(GRPC_ARG_KEEPALIVE_TIMEOUT_MS, Ms(o.keepalive.timeout_s));
  builder.AddChannelArgument(GRPC_ARG_KEEPALIVE_PERMIT_WITHOUT_CALLS,
                             o.keepalive.permit_without_calls ? 1 : 0);
  builder.AddChannelArgument(GRPC_ARG_HTTP2_MAX_PINGS_WITHOUT_DATA, 0);
  // One server per port: without this a second server would silently share it (SO_REUSEPORT).
  builder.AddChannelArgument(GRPC_ARG_ALLOW_REUSEPORT, 0);
  builder.AddChannelArgument(GRPC_ARG_HTTP2_MIN_RECV_PING_INTERVAL_WITHOUT_DATA_MS, 5000);
  {
    std::vector<std::unique_ptr<grpc::experimental::ServerInterceptorFactoryInterface>> icpt;
    icpt.push_back(
        MakeAuthInterceptorFactory(auth, limiter, o.auth.public_health, o.auth.public_reflection));
    builder.experimental().SetInterceptorCreators(std::move(icpt));
  }
  srv->server_ = builder.BuildAndStart();
  if (!srv->server_ || srv->port_ == 0) {
    srv->server_.reset();
    return UnavailableError("listen: cannot listen on '" + o.listen +
                            "' (address in use, or not an address of this host)");
  }
  if (grpc::HealthCheckServiceInterface* health = srv->server_->GetHealthCheckService()) {
    health->SetServingStatus("", true);
    health->SetServingStatus(nerfvins::v1::Localization::service_full_name(), true);
    if (o.limits.not_serving_when_full) {
      srv->sessions_->SetFullCallback([health](bool full) {
        spdlog::info("health: {} (limits.not_serving_when_full)",
                     full ? "NOT_SERVING, every session slot is taken" : "SERVING, a slot is free");
        health->SetServingStatus("", !full);
        health->SetServingStatus(nerfvins::v1::Localization::service_full_name(), !full);
      });
    }
  }
  if (!o.tls.enabled()) {
    const bool tokens = !resources->tokens.empty();
    spdlog::warn(
        "*** PLAINTEXT: no TLS on {}{}: everything on the wire, {}poses included, can be read and "
        "altered by anyone on the path. Configure tls.cert_file/tls.key_file. ***",
        srv->address(), o.insecure ? " (insecure: true)" : " (loopback)",
        tokens ? "the bearer tokens and " : "");
    if (tokens)
      spdlog::warn(
          "*** bearer tokens are accepted over plaintext: a listener on the path can "
          "steal them ***");
  }
  spdlog::info("nerfvins-server {} listening on {} ({}), max {} sessions, {}", NERFVINS_VERSION,
               srv->address(), o.tls.enabled() ? "TLS" : "plaintext, no TLS", o.max_sessions,
               resources->tokens.empty()
                   ? "authentication DISABLED (no tokens configured)"
                   : std::to_string(resources->tokens.size()) + " bearer token(s)");
  return srv;
}

void LocalizationServer::Shutdown() {
  if (shut_down_ || !server_) return;
  shut_down_ = true;
  const auto deadline = std::chrono::steady_clock::now() +
                        std::chrono::milliseconds(
                            static_cast<int64_t>(resources_->options.shutdown_deadline_s * 1000));
  spdlog::info("shutting down: ending {} session(s)", sessions_->Snapshot().active_sessions);
  if (grpc::HealthCheckServiceInterface* health = server_->GetHealthCheckService())
    health->Shutdown();
  // 1. Every stream ends with UNAVAILABLE after its queued poses are written;
  //    new ones are refused the same way.
  sessions_->ShutdownAll(UnavailableError("server shutting down"));
  // 2. Wait until every stream has delivered its status (a client that reads
  //    nothing can hold its stream until the deadline).
  if (!sessions_->WaitIdle(deadline))
    spdlog::warn("shutdown: some streams did not end before the deadline");
  // 3. Stop the gRPC server. What is left are unary calls in flight and
  //    connections the clients keep open: a short grace, then they are closed.
  const auto grace =
      std::min(deadline, std::chrono::steady_clock::now() + std::chrono::milliseconds(250));
  spdlog::debug("shutdown: streams ended, stopping the gRPC server");
  server_->Shutdown(std::chrono::system_clock::now() +
                    std::chrono::duration_cast<std::chrono::system_clock::duration>(
                        grace - std::chrono::steady_clock::now()));
  server_->Wait();
  // Sessions admitted in the meantime (refused at once) are gone too.
  sessions_->WaitIdle(std::chrono::steady_clock::now() + std::chrono::seconds(1));
  spdlog::info("shut down");
}

void LocalizationServer::Wait() {
  if (server_) server_->Wait();
}

}  // namespace nerfvins::service
