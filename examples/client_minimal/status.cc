// nerfvins-example-status: asks a nerfvins-server for its status, plugins and
// maps through the client library (nerfvins/client.h, NerfVins::client) and
// prints them. A minimal out-of-tree client (docs/PLUGINS.md section 8);
// nerfvins-example-stream (stream.cc) streams a session.
//
//   nerfvins-example-status [--token TOKEN] [--timeout SECONDS] HOST:PORT
//
// Exit codes: 0 on success, 1 when the server cannot be reached or an RPC
// fails (the status code and message are printed), 2 for bad arguments.
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <string>
#include <vector>

#include "nerfvins/client.h"

namespace {

namespace nvc = nerfvins::client;

void Usage(FILE* out) {
  std::fprintf(out,
               "usage: nerfvins-example-status [--token TOKEN] [--timeout SECONDS] HOST:PORT\n"
               "Prints a nerfvins-server's status, plugins and maps (plaintext gRPC).\n");
}

int Fail(const char* what, const nerfvins::Status& s) {
  std::fprintf(stderr, "nerfvins-example-status: %s failed: %s\n", what, s.ToString().c_str());
  return 1;
}

}  // namespace

int main(int argc, char** argv) {
  nvc::ConnectOptions co;
  co.address.clear();
  double timeout_s = 5.0;
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    if (arg == "-h" || arg == "--help") {
      Usage(stdout);
      return 0;
    } else if ((arg == "--token" || arg == "--timeout") && i + 1 < argc) {
      const std::string value = argv[++i];
      if (arg == "--token") {
        co.token = value;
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
    } else if (!arg.empty() && arg[0] != '-' && co.address.empty()) {
      co.address = arg;
    } else {
      std::fprintf(stderr, "nerfvins-example-status: unexpected argument '%s'\n", arg.c_str());
      Usage(stderr);
      return 2;
    }
  }
  if (co.address.empty()) {
    std::fprintf(stderr, "nerfvins-example-status: HOST:PORT is required\n");
    Usage(stderr);
    return 2;
  }

  co.connect_timeout_s = timeout_s;
  nerfvins::Result<std::unique_ptr<nvc::Client>> client = nvc::Client::Connect(co);
  if (!client.ok()) return Fail("Connect", client.status());

  nerfvins::Result<nvc::ServerStatusInfo> status = (*client)->GetStatus(timeout_s);
  if (!status.ok()) return Fail("GetStatus", status.status());
  std::printf("server %s, up %.1f s, sessions %d/%d\n", status->server_version.c_str(),
              status->uptime_seconds, status->active_sessions, status->max_sessions);

  nerfvins::Result<std::vector<nvc::PluginDescription>> plugins = (*client)->ListPlugins(timeout_s);
  if (!plugins.ok()) return Fail("ListPlugins", plugins.status());
  std::printf("%zu plugins:\n", plugins->size());
  for (const nvc::PluginDescription& p : *plugins)
    std::printf("  %s %s %s (ABI %u.%u) %s\n", p.kind.c_str(), p.name.c_str(), p.version.c_str(),
                p.abi_major, p.abi_minor, p.path.c_str());

  nerfvins::Result<std::vector<nvc::MapDescription>> maps = (*client)->ListMaps(timeout_s);
  if (!maps.ok()) return Fail("ListMaps", maps.status());
  std::printf("%zu maps:\n", maps->size());
  for (const nvc::MapDescription& m : *maps)
    std::printf("  %s (renderer %s, descriptor %s, %d keyframes)\n", m.id.c_str(),
                m.renderer_plugin.c_str(), m.descriptor_plugin.c_str(), m.num_keyframes);
  return 0;
}
