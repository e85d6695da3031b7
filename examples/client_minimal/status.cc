// nerfvins-example-status: asks a nerfvins-server for its status, plugins and
// maps through the generated gRPC API (nerfvins/v1/localization.proto) and
// prints them. A minimal out-of-tree client (docs/PLUGINS.md); a real AR app
// would rather link the client library's Session API or stream with
// Localize().
//
//   nerfvins-example-status [--token TOKEN] [--timeout SECONDS] HOST:PORT
//
// Exit codes: 0 on success, 1 when an RPC fails (the gRPC code and message are
// printed), 2 for bad arguments.
#include <grpcpp/grpcpp.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <string>

#include "nerfvins/v1/localization.grpc.pb.h"

namespace {

namespace pb = nerfvins::v1;

void Usage(FILE* out) {
  std::fprintf(out,
               "usage: nerfvins-example-status [--token TOKEN] [--timeout SECONDS] HOST:PORT\n"
               "Prints a nerfvins-server's status, plugins and maps (plaintext gRPC).\n");
}

/// A context with the deadline and the bearer token (if any).
std::unique_ptr<grpc::ClientContext> Context(double timeout_s, const std::string& token) {
  auto ctx = std::make_unique<grpc::ClientContext>();
  ctx->set_deadline(std::chrono::system_clock::now() +
                    std::chrono::milliseconds(static_cast<long long>(timeout_s * 1000)));
  if (!token.empty()) ctx->AddMetadata("authorization", "Bearer " + token);
  return ctx;
}

int Fail(const char* rpc, const grpc::Status& s) {
  std::fprintf(stderr, "nerfvins-example-status: %s failed: code %d: %s\n", rpc,
               static_cast<int>(s.error_code()), s.error_message().c_str());
  return 1;
}

}  // namespace

int main(int argc, char** argv) {
  std::string address, token;
  double timeout_s = 5.0;
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    if (arg == "-h" || arg == "--help") {
      Usage(stdout);
      return 0;
    } else if ((arg == "--token" || arg == "--timeout") && i + 1 < argc) {
      const std::string value = argv[++i];
      if (arg == "--token") {
        token = value;
      } else {
        char* end = nullptr;
        timeout_s = std::strtod(value.c_str(), &end);
        if (end == value.c_str() || *end != '\0' || !(timeout_s > 0)) {
          std::fprintf(stderr,
                       "nerfvins-example-status: --timeout must be a number > 0, got '%s'\n",
                       value.c_str());
          return 2;
        }
      }
    } else if (!arg.empty() && arg[0] != '-' && address.empty()) {
      address = arg;
    } else {
      std::fprintf(stderr, "nerfvins-example-status: unexpected argument '%s'\n", arg.c_str());
      Usage(stderr);
      return 2;
    }
  }
  if (address.empty()) {
    std::fprintf(stderr, "nerfvins-example-status: HOST:PORT is required\n");
    Usage(stderr);
    return 2;
  }

  const auto channel = grpc::CreateChannel(address, grpc::InsecureChannelCredentials());
  const auto stub = pb::Localization::NewStub(channel);

  pb::GetStatusResponse status;
  grpc::Status s =
      stub->GetStatus(Context(timeout_s, token).get(), pb::GetStatusRequest(), &status);
  if (!s.ok()) return Fail("GetStatus", s);
  std::printf("server %s, up %.1f s, sessions %d/%d\n", status.server_version().c_str(),
              status.uptime_seconds(), status.active_sessions(), status.max_sessions());

  pb::ListPluginsResponse plugins;
  s = stub->ListPlugins(Context(timeout_s, token).get(), pb::ListPluginsRequest(), &plugins);
  if (!s.ok()) return Fail("ListPlugins", s);
  std::printf("%d plugins:\n", plugins.plugins_size());
  for (const pb::PluginInfo& p : plugins.plugins())
    std::printf("  %s %s %s (ABI %u.%u) %s\n", p.kind().c_str(), p.name().c_str(),
                p.version().c_str(), p.abi_major(), p.abi_minor(), p.path().c_str());

  pb::ListMapsResponse maps;
  s = stub->ListMaps(Context(timeout_s, token).get(), pb::ListMapsRequest(), &maps);
  if (!s.ok()) return Fail("ListMaps", s);
  std::printf("%d maps:\n", maps.maps_size());
  for (const pb::MapInfo& m : maps.maps())
    std::printf("  %s (renderer %s, descriptor %s, %d keyframes)\n", m.id().c_str(),
                m.renderer_plugin().c_str(), m.descriptor_plugin().c_str(), m.num_keyframes());
  return 0;
}
