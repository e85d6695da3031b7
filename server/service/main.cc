// nerfvins-server: the localization server (see server/service/server.h).
//
//   nerfvins-server --config config/server.yaml [--listen ADDR] [--log-level info]
//                   [--port-file PATH] [--check-config]
//
// Exit codes: 0 after a graceful shutdown (SIGTERM / SIGINT: sessions drain
// their queued poses within shutdown_deadline_s), 1 when a second SIGTERM /
// SIGINT arrives during that shutdown (exit at once), 2 for a bad command
// line or config (the message names the key; --check-config also loads the
// TLS certificate and key and checks that they match), 3 when the server
// cannot start (e.g. the address is in use).
#include <spdlog/spdlog.h>

#include <unistd.h>
#include <CLI/CLI.hpp>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <thread>

#include "server/service/server.h"
#include "server/service/server_options.h"
#include "server/service/session_factory.h"

int main(int argc, char** argv) {
  using namespace nerfvins;
  CLI::App app{"nerfvins-server: NeRF-VINS localization server (gRPC nerfvins.v1.Localization)"};
  std::string config_path, listen, log_level, port_file, maps_dir;
  bool check_only = false;
  app.add_option("--config", config_path, "server config YAML (see config/server.yaml)")
      ->required();
  app.add_option("--listen", listen, "override `listen` (host:port; port 0 picks a free port)");
  app.add_option("--log-level", log_level,
                 "override `log_level` (trace|debug|info|warn|error|critical|off)");
  app.add_option("--port-file", port_file, "write the bound port to this file once listening");
  app.add_option("--maps-dir", maps_dir,
                 "override `maps.dir` (a folder of map folders; absolute, or relative to the "
                 "working directory)");
  app.add_flag("--check-config", check_only,
               "validate the config (files, presets, plugins) and exit");
  CLI11_PARSE(app, argc, argv);

  // Signals are taken by sigwait below; block them before gRPC starts threads.
  sigset_t signals;
  sigemptyset(&signals);
  sigaddset(&signals, SIGTERM);
  sigaddset(&signals, SIGINT);
  pthread_sigmask(SIG_BLOCK, &signals, nullptr);

  Result<service::ServerOptions> options = service::LoadServerOptions(config_path);
  if (!options.ok()) {
    std::cerr << "nerfvins-server: invalid config: " << options.status().message() << "\n";
    return 2;
  }
  if (!listen.empty()) options->listen = listen;
  if (!log_level.empty()) options->log_level = log_level;
  if (!maps_dir.empty()) options->maps.dir = std::filesystem::absolute(maps_dir).string();
  if (Status s = options->Validate(); !s.ok()) {
    std::cerr << "nerfvins-server: invalid option: " << s.message()
              << " (from --listen / --log-level / --maps-dir or " << config_path << ")\n";
    return 2;
  }
  spdlog::set_level(spdlog::level::from_str(options->log_level));
  spdlog::set_pattern("[%Y-%m-%d %H:%M:%S.%e] [%n] [%l] %v");
  spdlog::flush_on(spdlog::level::info);

  Result<std::shared_ptr<const service::ServerResources>> resources =
      service::PrepareServerResources(*options);
  if (!resources.ok()) {
    std::cerr << "nerfvins-server: invalid config: " << config_path << ": "
              << resources.status().message() << "\n";
    return 2;
  }
  if (Status s = service::CheckTlsFiles(options->tls); !s.ok()) {
    std::cerr << "nerfvins-server: invalid config: " << config_path << ": " << s.message() << "\n";
    return 2;
  }
  if (check_only) {
    std::cout << "nerfvins-server: config " << config_path << " is valid\n";
    return 0;
  }
  Result<std::unique_ptr<service::LocalizationServer>> server =
      service::LocalizationServer::Start(*resources);
  if (!server.ok()) {
    std::cerr << "nerfvins-server: cannot start: " << server.status().message() << "\n";
    return 3;
  }
  if (!port_file.empty()) {
    const std::string tmp = port_file + ".tmp";
    {
      std::ofstream out(tmp);
      out << (*server)->port() << "\n";
    }
    if (std::rename(tmp.c_str(), port_file.c_str()) != 0) {
      std::cerr << "nerfvins-server: cannot write --port-file " << port_file << "\n";
      (*server)->Shutdown();
      return 3;
    }
  }
  int sig = 0;
  sigwait(&signals, &sig);
  spdlog::info("received {}: shutting down (a second signal exits at once)",
               sig == SIGTERM ? "SIGTERM" : "SIGINT");
  // A second SIGTERM / SIGINT during the graceful shutdown: exit now.
  std::thread([signals] {
    int second = 0;
    sigset_t set = signals;
    if (sigwait(&set, &second) == 0) {
      static const char kMsg[] = "nerfvins-server: second signal during shutdown: exiting now\n";
      const ssize_t n = write(STDERR_FILENO, kMsg, sizeof(kMsg) - 1);
      (void)n;
      std::_Exit(1);
    }
  }).detach();
  (*server)->Shutdown();
  return 0;
}
