// nerfvins-health-probe: asks a gRPC server's standard health service
// (grpc.health.v1.Health/Check) whether it is SERVING. Used as the Docker
// HEALTHCHECK of the nerfvins-server image (docker/Dockerfile).
//
//   nerfvins-health-probe [--address HOST:PORT] [--service NAME] [--timeout S]
//                         [--wait] [--tls [--ca-file PEM] [--server-name NAME]] [--quiet]
//
// Exit codes: 0 = SERVING; 1 = anything else (NOT_SERVING, unknown service,
// nothing listening, deadline, TLS failure, bad command line). Docker reads
// 0 as healthy and 1 as unhealthy (2 is reserved there, so it is not used).
#include <CLI/CLI.hpp>
#include <cstdio>
#include <iostream>

#include "tools/health_probe/health_probe.h"

int main(int argc, char** argv) {
  using namespace nerfvins::health_probe;
  HealthProbeOptions o;
  bool quiet = false;
  CLI::App app{
      "nerfvins-health-probe: grpc.health.v1 Check against a gRPC server.\n"
      "Prints the serving status; exits 0 only when it is SERVING, else 1\n"
      "(NOT_SERVING, unknown service, unreachable, deadline, bad arguments)."};
  app.add_option("-a,--address", o.address, "server address host:port")->capture_default_str();
  app.add_option("-s,--service", o.service,
                 "service name to check; \"\" = the whole server (nerfvins-server also "
                 "answers for nerfvins.v1.Localization)")
      ->capture_default_str();
  app.add_option("-t,--timeout", o.timeout_s, "deadline of the call in seconds (0, 3600]")
      ->capture_default_str();
  app.add_flag("--wait", o.wait_for_ready,
               "wait for a connection until the deadline instead of failing at once when "
               "nothing listens");
  app.add_flag("--tls", o.tls, "connect with TLS");
  app.add_option("--ca-file", o.ca_file, "PEM root certificates for --tls (default: system roots)");
  app.add_option("--server-name", o.tls_server_name,
                 "--tls: the name on the server certificate when it differs from the host");
  app.add_flag("-q,--quiet", quiet, "print nothing; only the exit code tells");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int rc = app.exit(e);
    return rc == 0 ? 0 : 1;
  }

  nerfvins::Result<HealthProbeResult> r = RunHealthProbe(o);
  if (!r.ok()) {
    if (!quiet) std::cerr << "nerfvins-health-probe: " << r.status().ToString() << "\n";
    return 1;
  }
  if (!quiet) {
    std::printf("%s %s%s%s (%.1f ms)\n", o.address.c_str(), ServingStatusName(r->status),
                o.service.empty() ? "" : " service ", o.service.c_str(), r->elapsed_ms);
  }
  return r->status == ServingStatus::kServing ? 0 : 1;
}
