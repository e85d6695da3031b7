#include "client/loadtest/command.h"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <memory>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "client/loadtest/loadtest.h"

namespace nerfvins::client {

namespace {

namespace lt = loadtest;

struct LoadtestArgs {
  lt::LoadTestOptions options;
  lt::DatasetOptions dataset;  ///< dir: unused (dirs)
  std::vector<std::string> dirs;
  std::vector<int> sessions = {1};  ///< one run per entry, in order
  lt::RealTimeCriteria criteria;
  std::string rate = "realtime";
  std::string encoding = "jpeg";
  std::string json_path;
  std::string tls_roots_file;
  std::string token_file;
  bool find_max = false;
  int find_max_cap = 64;
  double cooldown_s = 3.0;
  bool quiet = false;
};

int Run(LoadtestArgs& a) {
  const char* me = "nerfvins-client loadtest";
  lt::LoadTestOptions& o = a.options;
  if (a.rate == "realtime") {
    o.rate = 1.0;
  } else {
    try {
      size_t pos = 0;
      o.rate = std::stod(a.rate, &pos);
      if (pos != a.rate.size()) throw std::invalid_argument(a.rate);
    } catch (const std::exception&) {
      std::cerr << me << ": --rate must be 'realtime' or a positive factor, got '" << a.rate
                << "'\n";
      return 2;
    }
  }
  Result<lt::WireEncoding> enc = lt::ParseWireEncoding(a.encoding);
  if (!enc.ok()) {
    std::cerr << me << ": " << enc.status().message() << "\n";
    return 2;
  }
  a.dataset.encoding = *enc;
  if (!a.tls_roots_file.empty()) {
    std::ifstream in(a.tls_roots_file);
    if (!in) {
      std::cerr << me << ": cannot read --tls-roots " << a.tls_roots_file << "\n";
      return 2;
    }
    std::stringstream ss;
    ss << in.rdbuf();
    o.connect.tls_root_certs_pem = ss.str();
    o.connect.tls = true;
  }
  {
    std::vector<std::string> warnings;
    Result<std::string> token =
        ResolveBearerToken(o.connect.token, a.token_file, o.connect.tls, &warnings);
    if (!token.ok()) {
      std::cerr << me << ": " << token.status().message() << "\n";
      return 2;
    }
    for (const std::string& w : warnings) std::cerr << me << ": WARNING: " << w << "\n";
    o.connect.token = *token;
  }
  o.progress = !a.quiet;
  // Only the part of the dataset the schedule reaches is encoded.
  a.dataset.max_duration_s = o.duration_s * o.rate;
  if (a.dirs.empty()) {
    std::cerr << me << ": --dataset is required\n";
    return 2;
  }
  a.dataset.dir = a.dirs.front();
  if (a.sessions.empty()) {
    std::cerr << me << ": --sessions is empty\n";
    return 2;
  }
  for (int n : a.sessions) {
    o.sessions = n;
    const Status s = o.Validate();
    if (!s.ok()) {
      std::cerr << me << ": " << s.message() << "\n";
      return 2;
    }
  }
  o.sessions = a.sessions.front();
  if (!(a.cooldown_s >= 0)) {
    std::cerr << me << ": --cooldown must be >= 0 s\n";
    return 2;
  }
  for (const Status& s : {o.Validate(), a.dataset.Validate(), a.criteria.Validate()}) {
    if (!s.ok()) {
      std::cerr << me << ": " << s.message() << "\n";
      return 2;
    }
  }
  if (a.find_max && a.find_max_cap < 1) {
    std::cerr << me << ": --find-max-cap must be >= 1\n";
    return 2;
  }
  if (!a.json_path.empty()) {
    // Fail before a long run, not after it.
    std::ofstream probe(a.json_path, std::ios::app);
    if (!probe) {
      std::cerr << me << ": cannot write --json " << a.json_path << "\n";
      return 2;
    }
  }

  lt::DatasetList datasets;
  for (const std::string& dir : a.dirs) {
    lt::DatasetOptions d = a.dataset;
    d.dir = dir;
    Result<std::shared_ptr<const lt::LoadTestDataset>> ds = lt::LoadDataset(d, !a.quiet);
    if (!ds.ok()) {
      std::cerr << me << ": " << ds.status().ToString() << "\n";
      return 1;
    }
    if (!a.quiet) {
      std::fprintf(
          stderr,
          "[loadtest] dataset %s: %zu frames at %.1f Hz, %zu IMU samples at %.0f Hz, %.1f s%s\n",
          (*ds)->dir.c_str(), (*ds)->frames.size(), (*ds)->frame_rate_hz, (*ds)->imu.size(),
          (*ds)->imu_rate_hz, NsToSec((*ds)->span_ns),
          NsToSec((*ds)->span_ns) < o.duration_s * o.rate - 0.05
              ? " (shorter than the duration: replayed in passes, a new session per pass)"
              : "");
    }
    datasets.push_back(std::move(*ds));
  }

  std::vector<lt::RunReport> runs;
  std::optional<lt::FindMaxReport> fm;
  if (a.find_max) {
    Result<lt::FindMaxReport> r =
        lt::RunFindMax(o, datasets, a.criteria, a.find_max_cap, a.cooldown_s);
    if (!r.ok()) {
      std::cerr << me << ": " << r.status().ToString() << "\n";
      return 1;
    }
    runs = r->trials;
    std::sort(runs.begin(), runs.end(), [](const lt::RunReport& x, const lt::RunReport& y) {
      return x.sessions < y.sessions;
    });
    fm = std::move(*r);
  } else {
    for (size_t i = 0; i < a.sessions.size(); ++i) {
      if (i > 0 && a.cooldown_s > 0)
        std::this_thread::sleep_for(
            std::chrono::microseconds(static_cast<int64_t>(a.cooldown_s * 1e6)));
      lt::LoadTestOptions oi = o;
      oi.sessions = a.sessions[i];
      Result<lt::RunReport> r = lt::RunLoadTest(oi, datasets, a.criteria);
      if (!r.ok()) {
        std::cerr << me << ": " << r.status().ToString() << "\n";
        return 1;
      }
      runs.push_back(std::move(*r));
    }
  }
  std::cout << lt::FormatTable(runs, a.criteria);
  if (fm) {
    std::cout << "\nfind-max: the largest N that holds real time is " << fm->max_sessions_holding
              << " (searched up to " << fm->cap << "; trials in order:";
    for (const lt::RunReport& r : fm->trials)
      std::cout << " " << r.sessions << (r.holds_real_time ? "+" : "-");
    std::cout << ")\n";
  }
  if (!a.json_path.empty()) {
    std::ofstream out(a.json_path, std::ios::trunc);
    out << lt::ToJson(runs, a.criteria, o, datasets, fm);
    if (!out) {
      std::cerr << me << ": cannot write --json " << a.json_path << "\n";
      return 1;
    }
    if (!a.quiet) std::fprintf(stderr, "[loadtest] wrote %s\n", a.json_path.c_str());
  }
  return 0;
}

}  // namespace

void AddLoadtestCommand(CLI::App& app, int* exit_code) {
  auto args = std::make_shared<LoadtestArgs>();
  lt::LoadTestOptions& o = args->options;
  lt::DatasetOptions& d = args->dataset;
  CLI::App* cmd = app.add_subcommand(
      "loadtest",
      "open-loop load test: N sessions stream a dataset at the sensor rate; frame->pose latency "
      "percentiles, throughput, drops, errors (--find-max: the largest N that holds real time)");
  cmd->footer(
      "Latency is measured from each frame's SCHEDULED send time (open loop: messages go out on "
      "the "
      "sensor clock whatever the responses) to the receipt of its pose, so a slow server cannot "
      "hide "
      "behind a slowed-down client (coordinated omission).\n\n"
      "Holds real time: " +
      lt::RealTimeDefinition(args->criteria) +
      " (defaults shown; --max-p99-ms and --max-drop-percent change them.)\n\n"
      "--find-max: N = 1, 2, 4, 8, ... until a run does not hold real time (or --find-max-cap / "
      "the "
      "server's max_sessions), then bisection; prints the largest N that held.\n\n"
      "Session i streams dataset i mod K of the K --dataset folders. Sessions start staggered over "
      "one "
      "frame period; a dataset shorter than the duration is replayed "
      "with a new session per pass. Exit: 0 the test ran (see the table / JSON for the verdict), 1 "
      "it "
      "could not run, 2 bad arguments.");
  cmd->add_option("--server", o.connect.address, "server address host:port")->required();
  cmd->add_option("--dataset", args->dirs,
                  "ASL dataset folder (holds mav0/); repeat it (or list several) to give session i "
                  "dataset i mod K")
      ->required();
  cmd->add_option(
         "--sessions", args->sessions,
         "concurrent sessions N; a list (1,2,4,8) runs one test per N, in order, --cooldown apart")
      ->delimiter(',')
      ->capture_default_str();
  cmd->add_option("--duration", o.duration_s, "seconds of schedule per run")->capture_default_str();
  cmd->add_option("--rate", args->rate, "realtime (the sensor rate) or a speed-up factor, e.g. 2")
      ->capture_default_str();
  cmd->add_option("--json", args->json_path, "write the results as JSON here");
  cmd->add_flag("--find-max", args->find_max, "search the largest N that holds real time");
  cmd->add_option("--find-max-cap", args->find_max_cap, "upper bound of the --find-max search")
      ->capture_default_str();
  cmd->add_option("--cooldown", args->cooldown_s,
                  "seconds between runs (--find-max trials, --sessions lists)")
      ->capture_default_str();
  cmd->add_option("--max-p99-ms", args->criteria.max_p99_ms,
                  "real time: p99 frame->pose latency bound, ms")
      ->capture_default_str();
  cmd->add_option("--max-drop-percent", args->criteria.max_drop_percent,
                  "real time: frames without a pose, percent of the frames scheduled")
      ->capture_default_str();
  cmd->add_option("--encoding", args->encoding, "frames on the wire: jpeg | raw")
      ->capture_default_str();
  cmd->add_option("--jpeg-quality", d.jpeg_quality, "JPEG quality [1, 100]")->capture_default_str();
  cmd->add_flag("--gray", d.gray, "convert frames to grey before encoding (default: as stored)");
  cmd->add_option(
      "--calib", d.camchain,
      "Kalibr camchain YAML for every dataset (default: <dataset>/kalibr_imucam_chain.yaml)");
  cmd->add_option("--imu-calib", d.imu_yaml,
                  "Kalibr IMU YAML for every dataset (default: <dataset>/kalibr_imu_chain.yaml)");
  cmd->add_option("--init", d.init,
                  "gt: the ground-truth state at the first frame (as `stream --init gt`); static: "
                  "from the IMU")
      ->capture_default_str();
  cmd->add_option("--preset", o.preset, "estimator preset on the server (default: the server's)");
  cmd->add_option("--map", o.map_id,
                  "map id: every session is a map session (use a preset with a map: section, e.g. "
                  "ar_table_map); default: VIO only");
  cmd->add_flag("--lossless", o.lossless,
                "ask for lossless sessions (backpressure instead of drops)");
  cmd->add_option("--imu-batch", o.imu_batch, "IMU samples per message")->capture_default_str();
  cmd->add_option("--drain-timeout", o.drain_timeout_s,
                  "seconds a session waits for its last poses after the schedule")
      ->capture_default_str();
  cmd->add_option("--server-pid", o.server_pid,
                  "pid of a local nerfvins-server: report its process CPU (/proc/<pid>/stat)");
  cmd->add_option("--token", o.connect.token,
                  "bearer token (visible in ps; prefer --token-file or $NERFVINS_TOKEN)");
  cmd->add_option("--token-file", args->token_file,
                  "file holding the bearer token (first non-comment line)");
  cmd->add_flag("--tls", o.connect.tls, "use TLS (system roots unless --tls-roots)");
  cmd->add_option("--tls-roots", args->tls_roots_file,
                  "PEM file of the roots to trust (implies --tls)");
  cmd->add_option("--tls-server-name", o.connect.tls_server_name,
                  "name to verify in the server certificate");
  cmd->add_option("--connect-timeout", o.connect.connect_timeout_s,
                  "seconds to wait for the server")
      ->capture_default_str();
  cmd->add_flag("--quiet", args->quiet, "no progress lines on stderr");
  cmd->callback([args, exit_code] { *exit_code = Run(*args); });
}

}  // namespace nerfvins::client
