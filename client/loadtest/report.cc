// Statistics, the real-time criterion and the outputs (table, JSON) of the
// load test (client/loadtest/loadtest.h).
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <nlohmann/json.hpp>
#include <sstream>

#include "client/loadtest/loadtest.h"

namespace nerfvins::client::loadtest {

double Percentile(const std::vector<double>& sorted, double q) {
  if (sorted.empty()) return std::numeric_limits<double>::quiet_NaN();
  q = std::clamp(q, 0.0, 100.0);
  // Nearest rank: the ceil(q/100 * n)-th smallest value (1-based), at least the first.
  const double n = static_cast<double>(sorted.size());
  size_t rank = static_cast<size_t>(std::ceil(q / 100.0 * n - 1e-9));
  rank = std::clamp<size_t>(rank, 1, sorted.size());
  return sorted[rank - 1];
}

LatencySummary Summarize(std::vector<double> v) {
  LatencySummary s;
  s.count = static_cast<int64_t>(v.size());
  if (v.empty()) {
    const double nan = std::numeric_limits<double>::quiet_NaN();
    s.p50 = s.p90 = s.p95 = s.p99 = s.max = s.mean = nan;
    return s;
  }
  std::sort(v.begin(), v.end());
  s.p50 = Percentile(v, 50);
  s.p90 = Percentile(v, 90);
  s.p95 = Percentile(v, 95);
  s.p99 = Percentile(v, 99);
  s.max = v.back();
  double sum = 0;
  for (double x : v) sum += x;
  s.mean = sum / static_cast<double>(v.size());
  return s;
}

Status RealTimeCriteria::Validate() const {
  if (!(max_p99_ms > 0) || !std::isfinite(max_p99_ms))
    return InvalidArgumentError("--max-p99-ms must be > 0, got " + std::to_string(max_p99_ms));
  if (!(max_drop_percent >= 0) || max_drop_percent > 100)
    return InvalidArgumentError("--max-drop-percent must be in [0, 100], got " +
                                std::to_string(max_drop_percent));
  return Status::Ok();
}

namespace {

std::string Fmt(const char* f, double v) {
  char buf[64];
  std::snprintf(buf, sizeof(buf), f, v);
  return buf;
}

}  // namespace

std::string RealTimeDefinition(const RealTimeCriteria& c) {
  std::ostringstream os;
  os << "N sessions hold real time when, over the whole run: (1) no session ends with an error "
        "(every "
        "stream ends OK and every scheduled frame is sent); (2) the 99th percentile of the "
        "frame->pose "
        "latency, measured from each frame's scheduled send time (its sensor stamp on the wall "
        "clock of an "
        "open-loop schedule at the sensor rate) to the receipt of its pose, is <= "
     << Fmt("%g", c.max_p99_ms)
     << " ms; (3) frames without a pose (dropped by the server or never answered) are <= "
     << Fmt("%g", c.max_drop_percent) << " % of the frames scheduled.";
  return os.str();
}

void EvaluateRealTime(const RealTimeCriteria& c, RunReport* r) {
  std::vector<std::string> why;
  int64_t errors = 0;
  for (const auto& [code, count] : r->errors) errors += count;
  if (errors > 0) why.push_back(std::to_string(errors) + " session error(s)");
  if (r->frames_sent < r->frames_scheduled)
    why.push_back(std::to_string(r->frames_scheduled - r->frames_sent) +
                  " scheduled frame(s) not sent");
  if (r->latency.count == 0) {
    why.push_back("no pose received");
  } else if (!(r->latency.p99 <= c.max_p99_ms)) {
    why.push_back("p99 " + Fmt("%.1f", r->latency.p99) + " ms > " + Fmt("%g", c.max_p99_ms) +
                  " ms");
  }
  if (!(r->drop_percent <= c.max_drop_percent))
    why.push_back("drops " + Fmt("%.2f", r->drop_percent) + " % > " +
                  Fmt("%g", c.max_drop_percent) + " %");
  r->holds_real_time = why.empty();
  if (r->holds_real_time) {
    r->verdict = "holds real time (p99 " + Fmt("%.1f", r->latency.p99) +
                 " ms <= " + Fmt("%g", c.max_p99_ms) + " ms, drops " +
                 Fmt("%.2f", r->drop_percent) + " % <= " + Fmt("%g", c.max_drop_percent) +
                 " %, no errors)";
  } else {
    std::string s = "does NOT hold real time: ";
    for (size_t i = 0; i < why.size(); ++i) s += (i ? "; " : "") + why[i];
    r->verdict = s;
  }
}

std::string FormatTable(const std::vector<RunReport>& runs, const RealTimeCriteria& c) {
  std::ostringstream os;
  char line[512];
  std::snprintf(line, sizeof(line), "%4s %7s %7s %7s %7s %7s %8s %8s %9s %9s %6s %6s  %s\n", "N",
                "p50ms", "p90ms", "p95ms", "p99ms", "maxms", "poses/s", "MB/s", "nopose", "srvdrop",
                "errors", "est.ms", "real time?");
  os << line;
  for (const RunReport& r : runs) {
    int64_t errors = 0;
    for (const auto& [code, count] : r.errors) errors += count;
    std::snprintf(line, sizeof(line),
                  "%4d %7.1f %7.1f %7.1f %7.1f %7.1f %8.1f %8.2f %9lld %9lld %6lld %6.1f  %s\n",
                  r.sessions, r.latency.p50, r.latency.p90, r.latency.p95, r.latency.p99,
                  r.latency.max, r.poses_per_s, r.bytes_per_s / 1e6,
                  static_cast<long long>(r.frames_without_pose),
                  static_cast<long long>(r.server_frames_dropped), static_cast<long long>(errors),
                  r.server_cpu.estimator_ms_per_frame, r.holds_real_time ? "yes" : "NO");
    os << line;
  }
  os << "\nlatency: scheduled send -> pose receipt (open loop); nopose: frames without a pose; "
        "srvdrop: "
        "PoseEstimate.frames_dropped;\nest.ms: estimator CPU per frame (GetStatus cpu_seconds / "
        "frames_processed)\n";
  for (const RunReport& r : runs) {
    std::snprintf(
        line, sizeof(line),
        "N=%d: %lld/%lld frames sent, server latency p50 %.1f / p99 %.1f ms, send lag p99 %.1f ms, "
        "estimator %.2f cores (%d sessions seen), client %.2f cores",
        r.sessions, static_cast<long long>(r.frames_sent),
        static_cast<long long>(r.frames_scheduled), r.server_latency.p50, r.server_latency.p99,
        r.send_lag.p99, r.server_cpu.estimator_cores, r.server_cpu.sessions_matched,
        r.client_cpu_s / r.duration_s);
    os << line;
    if (r.server_cpu.process_cores) {
      std::snprintf(line, sizeof(line), ", server process %.2f cores (%d threads)",
                    *r.server_cpu.process_cores, r.server_cpu.process_threads.value_or(0));
      os << line;
    }
    std::snprintf(line, sizeof(line), ", loadavg %.1f -> %.1f\n", r.loadavg_start, r.loadavg_end);
    os << line;
    if (r.poses_with_map_matches > 0) {
      std::snprintf(
          line, sizeof(line),
          "  map: %lld of %lld poses fused map matches (%.1f per second per session)\n",
          static_cast<long long>(r.poses_with_map_matches),
          static_cast<long long>(r.poses_received),
          static_cast<double>(r.poses_with_map_matches) / (r.duration_s * std::max(1, r.sessions)));
      os << line;
    }
    for (const auto& [code, count] : r.errors) os << "  errors " << code << ": " << count << "\n";
    for (const std::string& m : r.error_messages) os << "  " << m << "\n";
    os << "  " << r.verdict << "\n";
  }
  os << "\nreal time: " << RealTimeDefinition(c) << "\n";
  return os.str();
}

namespace {

nlohmann::json Num(double v) {
  if (!std::isfinite(v)) return nullptr;  // JSON has no NaN
  return v;
}

nlohmann::json ToJson(const LatencySummary& s) {
  return {{"count", s.count},  {"p50", Num(s.p50)}, {"p90", Num(s.p90)},  {"p95", Num(s.p95)},
          {"p99", Num(s.p99)}, {"max", Num(s.max)}, {"mean", Num(s.mean)}};
}

nlohmann::json ToJson(const RunReport& r) {
  nlohmann::json j;
  j["sessions"] = r.sessions;
  j["duration_s"] = r.duration_s;
  j["rate"] = r.rate;
  j["wall_s"] = r.wall_s;
  j["sessions_opened"] = r.sessions_opened;
  j["frames_scheduled"] = r.frames_scheduled;
  j["frames_sent"] = r.frames_sent;
  j["poses_received"] = r.poses_received;
  j["poses_with_map_matches"] = r.poses_with_map_matches;
  j["frames_without_pose"] = r.frames_without_pose;
  j["server_frames_dropped"] = r.server_frames_dropped;
  j["drop_percent"] = Num(r.drop_percent);
  j["latency_ms"] = ToJson(r.latency);
  j["server_latency_ms"] = ToJson(r.server_latency);
  j["send_lag_ms"] = ToJson(r.send_lag);
  j["poses_per_s"] = Num(r.poses_per_s);
  j["bytes_per_s"] = Num(r.bytes_per_s);
  j["frames_per_s_scheduled"] = Num(r.frames_per_s_scheduled);
  j["errors"] = r.errors;
  j["error_messages"] = r.error_messages;
  nlohmann::json cpu;
  cpu["sessions_matched"] = r.server_cpu.sessions_matched;
  cpu["estimator_cpu_s"] = r.server_cpu.estimator_cpu_s;
  cpu["frames_processed"] = r.server_cpu.frames_processed;
  cpu["estimator_ms_per_frame"] = Num(r.server_cpu.estimator_ms_per_frame);
  cpu["estimator_cores"] = Num(r.server_cpu.estimator_cores);
  cpu["process_cpu_s"] =
      r.server_cpu.process_cpu_s ? nlohmann::json(*r.server_cpu.process_cpu_s) : nullptr;
  cpu["process_cores"] =
      r.server_cpu.process_cores ? nlohmann::json(*r.server_cpu.process_cores) : nullptr;
  cpu["process_threads"] =
      r.server_cpu.process_threads ? nlohmann::json(*r.server_cpu.process_threads) : nullptr;
  j["server_cpu"] = cpu;
  j["client_cpu_s"] = r.client_cpu_s;
  j["loadavg_start"] = r.loadavg_start;
  j["loadavg_end"] = r.loadavg_end;
  j["holds_real_time"] = r.holds_real_time;
  j["verdict"] = r.verdict;
  return j;
}

}  // namespace

std::string ToJson(const std::vector<RunReport>& runs, const RealTimeCriteria& c,
                   const LoadTestOptions& o, const LoadTestDataset& ds,
                   const std::optional<FindMaxReport>& find_max) {
  // A non-owning handle: ToJson only reads the dataset during the call.
  return ToJson(
      runs, c, o,
      DatasetList{std::shared_ptr<const LoadTestDataset>(&ds, [](const LoadTestDataset*) {})},
      find_max);
}

std::string ToJson(const std::vector<RunReport>& runs, const RealTimeCriteria& c,
                   const LoadTestOptions& o, const DatasetList& datasets,
                   const std::optional<FindMaxReport>& find_max) {
  nlohmann::json j;
  j["tool"] = "nerfvins-client loadtest";
  j["definition"] = {
      {"latency",
       "frame->pose latency: from the frame's scheduled send time (open loop: scheduled(t) = "
       "pass_start + "
       "(t - t_first_imu) / rate, never delayed by responses) to the receipt of its PoseEstimate "
       "on the "
       "client, matched by camera stamp; frames without a pose are counted, not timed"},
      {"percentile", "nearest rank over all frames of all sessions"},
      {"holds_real_time", RealTimeDefinition(c)},
      {"find_max",
       "N = 1, 2, 4, ... until a run does not hold real time (or the cap), then bisection; the "
       "largest N "
       "that held"},
      {"bytes_per_s",
       "serialized protobuf bytes of the frame and IMU messages sent (no HTTP/2 or TCP framing)"}};
  j["criteria"] = {{"max_p99_ms", c.max_p99_ms}, {"max_drop_percent", c.max_drop_percent}};
  nlohmann::json dsets = nlohmann::json::array();
  for (const std::shared_ptr<const LoadTestDataset>& d : datasets) {
    if (!d) continue;
    const LoadTestDataset& ds = *d;
    dsets.push_back(
        {{"dir", ds.dir},
         {"frames", ds.frames.size()},
         {"imu_samples", ds.imu.size()},
         {"span_s", NsToSec(ds.span_ns)},
         {"frame_rate_hz", ds.frame_rate_hz},
         {"imu_rate_hz", ds.imu_rate_hz},
         {"image_width", ds.camera.camera.width()},
         {"image_height", ds.camera.camera.height()},
         {"encoding",
          ds.frames.empty()
              ? ""
              : (ds.frames.front().data.encoding == FrameEncoding::kJpeg ? "jpeg" : "raw")},
         {"init", ds.initial_state ? "gt" : "static"}});
  }
  j["config"] = {{"server", o.connect.address},
                 {"duration_s", o.duration_s},
                 {"rate", o.rate},
                 {"imu_batch", o.imu_batch},
                 {"preset", o.preset},
                 {"lossless", o.lossless},
                 {"session_dataset", "session i streams datasets[i % datasets.size()]"},
                 {"datasets", dsets}};
  nlohmann::json arr = nlohmann::json::array();
  for (const RunReport& r : runs) arr.push_back(ToJson(r));
  j["runs"] = arr;
  if (find_max) {
    j["find_max"] = {{"max_sessions_holding_real_time", find_max->max_sessions_holding},
                     {"cap", find_max->cap},
                     {"trials", [&] {
                        nlohmann::json t = nlohmann::json::array();
                        for (const RunReport& r : find_max->trials)
                          t.push_back({{"sessions", r.sessions},
                                       {"holds_real_time", r.holds_real_time},
                                       {"verdict", r.verdict}});
                        return t;
                      }()}};
  }
  return j.dump(2) + "\n";
}

}  // namespace nerfvins::client::loadtest
