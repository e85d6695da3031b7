// The load-test runner: sessions, the open-loop schedule, latency recording
// and find-max (see client/loadtest/loadtest.h).
#include "client/loadtest/loadtest.h"

#include <sys/resource.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <condition_variable>
#include <cstdio>
#include <fstream>
#include <mutex>
#include <sstream>
#include <thread>
#include <unordered_map>

namespace nerfvins::client::loadtest {

using Clock = std::chrono::steady_clock;

Status LoadTestOptions::Validate() const {
  if (connect.address.empty()) return InvalidArgumentError("--server is empty");
  if (sessions < 1 || sessions > 4096)
    return InvalidArgumentError("--sessions must be in [1, 4096], got " + std::to_string(sessions));
  if (!(duration_s > 0) || !std::isfinite(duration_s))
    return InvalidArgumentError("--duration must be > 0 s, got " + std::to_string(duration_s));
  if (!(rate > 0) || rate > 100)
    return InvalidArgumentError("--rate must be 'realtime' or a factor in (0, 100], got " +
                                std::to_string(rate));
  if (imu_batch < 1 || imu_batch > 1000)
    return InvalidArgumentError("--imu-batch must be in [1, 1000], got " +
                                std::to_string(imu_batch));
  if (!(drain_timeout_s >= 0) || drain_timeout_s > 600)
    return InvalidArgumentError("--drain-timeout must be in [0, 600] s, got " +
                                std::to_string(drain_timeout_s));
  if (server_pid < 0) return InvalidArgumentError("--server-pid must be >= 0");
  return Status::Ok();
}

Schedule BuildSchedule(const LoadTestDataset& ds, int imu_batch, double rate) {
  Schedule s;
  const int64_t offset_ns = SecToNs(ds.camera.time_offset_s);
  auto wall = [&](int64_t t_imu) {
    return static_cast<int64_t>(std::llround(static_cast<double>(t_imu - ds.t0_ns) / rate));
  };
  s.frame_offset_ns.resize(ds.frames.size());
  size_t i = 0;  // next IMU sample
  int pending_begin = 0;
  for (size_t k = 0; k <= ds.frames.size(); ++k) {
    const bool have_frame = k < ds.frames.size();
    const int64_t t_frame =
        have_frame ? ds.frames[k].t_ns + offset_ns : std::numeric_limits<int64_t>::max();
    // IMU strictly before the frame's imu time, plus the sample at it (IMU first).
    while (i < ds.imu.size() && ds.imu[i].t_ns <= t_frame) {
      ++i;
      if (static_cast<int>(i) - pending_begin >= imu_batch) {
        s.steps.push_back({wall(ds.imu[i - 1].t_ns), pending_begin, static_cast<int>(i), -1});
        pending_begin = static_cast<int>(i);
      }
    }
    if (have_frame) {
      s.frame_offset_ns[k] = wall(t_frame);
      s.steps.push_back({wall(t_frame), pending_begin, static_cast<int>(i), static_cast<int>(k)});
      pending_begin = static_cast<int>(i);
      s.frame_of_t_ns[ds.frames[k].t_ns] = static_cast<int>(k);
    }
  }
  if (pending_begin < static_cast<int>(ds.imu.size()))
    s.steps.push_back(
        {wall(ds.imu.back().t_ns), pending_begin, static_cast<int>(ds.imu.size()), -1});
  const double frame_rate = ds.frame_rate_hz > 0 ? ds.frame_rate_hz : 30.0;
  s.frame_period_ns = static_cast<int64_t>(std::llround(1e9 / (frame_rate * rate)));
  s.pass_period_ns = (s.steps.empty() ? 0 : s.steps.back().offset_ns) + s.frame_period_ns;
  return s;
}

namespace {

double CpuSecondsSelf() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return static_cast<double>(u.ru_utime.tv_sec + u.ru_stime.tv_sec) +
         1e-6 * static_cast<double>(u.ru_utime.tv_usec + u.ru_stime.tv_usec);
}

double LoadAverage1() {
  std::ifstream in("/proc/loadavg");
  double l = 0;
  if (in) in >> l;
  return l;
}

// utime + stime (s) and the thread count of a process, from /proc/<pid>/stat.
bool ProcessCpu(int pid, double* cpu_s, int* threads) {
  std::ifstream in("/proc/" + std::to_string(pid) + "/stat");
  if (!in) return false;
  std::string line;
  std::getline(in, line);
  const size_t rp = line.rfind(')');  // the command may contain spaces
  if (rp == std::string::npos) return false;
  std::istringstream is(line.substr(rp + 2));
  std::vector<std::string> f;
  std::string tok;
  while (is >> tok) f.push_back(tok);
  // Fields after ")": state(3) ... utime(14) stime(15) ... num_threads(20);
  // index = field number - 3.
  if (f.size() < 18) return false;
  const double ticks = static_cast<double>(sysconf(_SC_CLK_TCK));
  *cpu_s = (std::stod(f[11]) + std::stod(f[12])) / ticks;
  *threads = std::stoi(f[17]);
  return true;
}

// Results of one session slot (one simulated device over the whole run).
struct SlotResult {
  std::vector<double> latency_ms;
  std::vector<double> server_latency_ms;
  std::vector<double> send_lag_ms;
  int64_t frames_scheduled = 0;
  int64_t frames_sent = 0;
  int64_t poses = 0;
  int64_t poses_with_map_matches = 0;  ///< map sessions: poses that fused map matches
  int64_t server_dropped = 0;
  int64_t sessions_opened = 0;
  int64_t bytes_sent = 0;
  std::vector<std::pair<StatusCode, std::string>> errors;
};

// The per-pass pose bookkeeping, written by the session's reader thread.
struct PassRecorder {
  const Schedule* schedule = nullptr;
  Clock::time_point pass_start;
  std::mutex mu;
  std::vector<char> got;  ///< per frame: a pose arrived
  std::vector<char> sent;
  std::vector<double> latency_ms;
  std::vector<double> server_latency_ms;
  std::atomic<int64_t> matched{0};
  std::atomic<int64_t> with_map_matches{0};
  std::atomic<int64_t> last_dropped{0};
  int64_t unmatched = 0;

  void OnPose(const PoseUpdate& p) {
    const Clock::time_point now = Clock::now();
    last_dropped = p.frames_dropped;
    auto it = schedule->frame_of_t_ns.find(p.t_ns);
    std::lock_guard<std::mutex> lk(mu);
    if (it == schedule->frame_of_t_ns.end() || !sent[it->second] || got[it->second]) {
      ++unmatched;
      return;
    }
    got[it->second] = 1;
    const Clock::time_point scheduled =
        pass_start + std::chrono::nanoseconds(schedule->frame_offset_ns[it->second]);
    latency_ms.push_back(std::chrono::duration<double, std::milli>(now - scheduled).count());
    server_latency_ms.push_back(p.latency_ms);
    if (p.num_map_matches > 0) ++with_map_matches;
    ++matched;
  }
};

// Everything the slots share during a run.
struct RunContext {
  const LoadTestOptions* options = nullptr;
  // Per dataset (slot i uses entry i % size()).
  std::vector<const LoadTestDataset*> datasets;
  std::vector<Schedule> schedules;
  std::vector<SessionOptions> session_options;
  std::string name_prefix;  ///< client_name prefix unique to this run
  Clock::time_point start;
  Clock::time_point end;  ///< start + duration: nothing is scheduled at or after it
  // Released by the main thread after the end-of-schedule GetStatus.
  std::mutex latch_mu;
  std::condition_variable latch_cv;
  bool snapshot_taken = false;
};

void WaitForSnapshot(RunContext& ctx) {
  std::unique_lock<std::mutex> lk(ctx.latch_mu);
  ctx.latch_cv.wait_until(lk, ctx.end + std::chrono::seconds(15),
                          [&] { return ctx.snapshot_taken; });
}

// Runs one slot: passes over the dataset until the end of the schedule.
// `first` is the session opened before the clock started (may be an error).
void RunSlot(RunContext& ctx, int slot, Client* client, Result<std::unique_ptr<Session>> first,
             std::shared_ptr<PassRecorder> first_rec, SlotResult* out) {
  const size_t k = static_cast<size_t>(slot) % ctx.datasets.size();
  const Schedule& sch = ctx.schedules[k];
  const LoadTestDataset& ds = *ctx.datasets[k];
  const int n = ctx.options->sessions;
  Clock::time_point pass_start =
      ctx.start + std::chrono::nanoseconds(sch.frame_period_ns * slot / std::max(1, n));
  // Frames scheduled for this slot over the whole run (the schedule is fixed).
  for (Clock::time_point ps = pass_start; ps < ctx.end;
       ps += std::chrono::nanoseconds(sch.pass_period_ns)) {
    for (int64_t off : sch.frame_offset_ns)
      if (ps + std::chrono::nanoseconds(off) < ctx.end) ++out->frames_scheduled;
    if (sch.pass_period_ns <= 0) break;
  }

  bool first_pass = true;
  bool stop = false;
  while (!stop && pass_start < ctx.end) {
    std::shared_ptr<PassRecorder> rec;
    Result<std::unique_ptr<Session>> session = UnavailableError("not opened");
    if (first_pass) {
      session = std::move(first);
      rec = std::move(first_rec);
      first_pass = false;
    } else {
      rec = std::make_shared<PassRecorder>();
      rec->schedule = &sch;
      rec->got.assign(ds.frames.size(), 0);
      rec->sent.assign(ds.frames.size(), 0);
      SessionOptions so = ctx.session_options[k];
      so.client_name = ctx.name_prefix + "-s" + std::to_string(slot) + "-p" +
                       std::to_string(out->sessions_opened);
      SessionCallbacks cb;
      PassRecorder* raw = rec.get();
      cb.on_pose = [raw](const PoseUpdate& p) { raw->OnPose(p); };
      session = client->OpenSession(so, cb);
    }
    if (!session.ok()) {
      out->errors.emplace_back(
          session.status().code(),
          "slot " + std::to_string(slot) + ": opening a session: " + session.status().message());
      break;
    }
    rec->pass_start = pass_start;
    ++out->sessions_opened;
    Session& s = **session;

    // ---- the open-loop schedule of this pass ----
    Status push = Status::Ok();
    int64_t frames_sent = 0;
    bool last_pass = false;
    std::vector<ImuSample> batch;
    for (const ScheduleStep& st : sch.steps) {
      const Clock::time_point due = pass_start + std::chrono::nanoseconds(st.offset_ns);
      if (due >= ctx.end) {
        last_pass = true;
        break;
      }
      std::this_thread::sleep_until(due);
      if (st.imu_end > st.imu_begin) {
        batch.assign(ds.imu.begin() + st.imu_begin, ds.imu.begin() + st.imu_end);
        push = s.PushImu(batch);
        out->bytes_sent += ds.imu_sample_wire_bytes * (st.imu_end - st.imu_begin);
        if (!push.ok()) break;
      }
      if (st.frame >= 0) {
        {
          std::lock_guard<std::mutex> lk(rec->mu);
          rec->sent[st.frame] = 1;
        }
        push = s.PushFrame(ds.frames[st.frame].data);  // flushes the IMU first
        if (!push.ok()) {
          std::lock_guard<std::mutex> lk(rec->mu);
          rec->sent[st.frame] = 0;
          break;
        }
        ++frames_sent;
        out->bytes_sent += ds.frames[st.frame].wire_bytes;
        out->send_lag_ms.push_back(
            std::chrono::duration<double, std::milli>(Clock::now() - due).count());
      } else {
        push = s.Flush();
        if (!push.ok()) break;
      }
    }
    const Clock::time_point next_pass = pass_start + std::chrono::nanoseconds(sch.pass_period_ns);
    if (next_pass >= ctx.end) last_pass = true;
    out->frames_sent += frames_sent;

    if (push.ok()) {
      if (last_pass) WaitForSnapshot(ctx);
      // Drain: wait for the poses (or server-reported drops) of every frame sent.
      const Clock::time_point drain_deadline =
          Clock::now() +
          std::chrono::microseconds(static_cast<int64_t>(ctx.options->drain_timeout_s * 1e6));
      while (rec->matched.load() + rec->last_dropped.load() < frames_sent && !s.done() &&
             Clock::now() < drain_deadline)
        std::this_thread::sleep_for(std::chrono::milliseconds(2));
      Status final_status;
      if (rec->matched.load() + rec->last_dropped.load() < frames_sent && !s.done()) {
        const int64_t missing = frames_sent - rec->matched.load() - rec->last_dropped.load();
        s.Cancel();
        out->errors.emplace_back(StatusCode::kDeadlineExceeded,
                                 "slot " + std::to_string(slot) + ": " + std::to_string(missing) +
                                     " frames still without a pose " +
                                     std::to_string(ctx.options->drain_timeout_s) +
                                     " s after the schedule (--drain-timeout); session cancelled");
      } else {
        final_status = s.Close("loadtest: end of pass");
        if (!final_status.ok()) {
          out->errors.emplace_back(
              final_status.code(),
              "slot " + std::to_string(slot) + ": the stream ended with " + final_status.message());
          stop = true;
        }
      }
    } else {
      // The stream is over: the push returned the server's final status.
      out->errors.emplace_back(push.code(), "slot " + std::to_string(slot) + ": " + push.message());
      s.Cancel();
      stop = true;
    }
    int64_t dropped = rec->last_dropped.load();
    if (std::optional<SessionSummary> sum = s.summary())
      dropped = std::max(dropped, sum->frames_dropped);
    out->server_dropped += dropped;
    session->reset();  // joins the reader: rec is complete now
    out->poses += rec->matched.load();
    out->poses_with_map_matches += rec->with_map_matches.load();
    out->latency_ms.insert(out->latency_ms.end(), rec->latency_ms.begin(), rec->latency_ms.end());
    out->server_latency_ms.insert(out->server_latency_ms.end(), rec->server_latency_ms.begin(),
                                  rec->server_latency_ms.end());
    pass_start = next_pass;
  }
}

}  // namespace

Result<RunReport> RunLoadTest(const LoadTestOptions& options,
                              std::shared_ptr<const LoadTestDataset> dataset,
                              const RealTimeCriteria& criteria) {
  return RunLoadTest(options, DatasetList{std::move(dataset)}, criteria);
}

Result<RunReport> RunLoadTest(const LoadTestOptions& options, const DatasetList& datasets,
                              const RealTimeCriteria& criteria) {
  NV_RETURN_IF_ERROR(options.Validate());
  NV_RETURN_IF_ERROR(criteria.Validate());
  if (datasets.empty()) return InvalidArgumentError("loadtest: no dataset");
  static std::atomic<int> run_counter{0};
  RunContext ctx;
  ctx.options = &options;
  for (size_t k = 0; k < datasets.size(); ++k) {
    if (!datasets[k] || datasets[k]->frames.empty())
      return InvalidArgumentError("loadtest: dataset " + std::to_string(k) +
                                  (datasets[k] ? " (" + datasets[k]->dir + ")" : std::string()) +
                                  " has no frames");
    const LoadTestDataset& ds = *datasets[k];
    ctx.datasets.push_back(&ds);
    ctx.schedules.push_back(BuildSchedule(ds, options.imu_batch, options.rate));
    SessionOptions so;
    so.camera = ds.camera;
    so.imu_noise = ds.imu_noise;
    so.initial_state = ds.initial_state;
    so.preset = options.preset;
    so.map_id = options.map_id;
    if (!options.map_id.empty()) {
      // No silent identity: a session initialized statically lives in its
      // own world, not the map's (and there is no map-based initialization
      // yet), so its renders would land in the wrong place.
      if (!so.initial_state) {
        return InvalidArgumentError(
            "loadtest: --map needs --init gt (dataset " + ds.dir +
            " starts statically: its world is not the map's, and there is no map-based "
            "initialization yet)");
      }
      so.initial_state_in_map = true;  // simulated data: the ground truth is in the map's world
    }
    so.lossless = options.lossless;
    so.imu_batch_size = options.imu_batch;
    ctx.session_options.push_back(std::move(so));
  }
  const int n = options.sessions;
  ctx.name_prefix =
      options.client_name + "-" + std::to_string(getpid()) + "-r" + std::to_string(run_counter++);

  NV_ASSIGN_OR_RETURN(std::unique_ptr<Client> status_client, Client::Connect(options.connect));

  // ---- connect and open every session before the clock starts ----
  if (options.progress)
    std::fprintf(stderr, "[loadtest] N=%d: opening %d sessions on %s (%zu dataset%s)\n", n, n,
                 options.connect.address.c_str(), ctx.datasets.size(),
                 ctx.datasets.size() == 1 ? "" : "s");
  std::vector<std::unique_ptr<Client>> clients(n);
  std::vector<Result<std::unique_ptr<Session>>> firsts;
  std::vector<std::shared_ptr<PassRecorder>> recs(n);
  firsts.reserve(n);
  for (int i = 0; i < n; ++i) {
    // One client per simulated device, each on its own TCP connection like
    // real devices. gRPC shares one connection between channels whose
    // arguments are equal (its global subchannel pool) and ConnectOptions has
    // no switch for that, so each device's channel gets a distinct (and
    // harmless) max message size, 1 byte less per device.
    ConnectOptions co = options.connect;
    co.max_message_bytes = std::max(1 << 20, options.connect.max_message_bytes - i);
    Result<std::unique_ptr<Client>> c = Client::Connect(co);
    if (!c.ok()) {
      firsts.emplace_back(c.status());
      continue;
    }
    clients[i] = std::move(*c);
    const size_t k = static_cast<size_t>(i) % ctx.datasets.size();
    recs[i] = std::make_shared<PassRecorder>();
    recs[i]->schedule = &ctx.schedules[k];
    recs[i]->got.assign(ctx.datasets[k]->frames.size(), 0);
    recs[i]->sent.assign(ctx.datasets[k]->frames.size(), 0);
    SessionOptions s = ctx.session_options[k];
    s.client_name = ctx.name_prefix + "-s" + std::to_string(i) + "-p0";
    SessionCallbacks cb;
    PassRecorder* raw = recs[i].get();
    cb.on_pose = [raw](const PoseUpdate& p) { raw->OnPose(p); };
    firsts.push_back(clients[i]->OpenSession(s, cb));
  }

  // ---- run ----
  RunReport report;
  report.sessions = n;
  report.duration_s = options.duration_s;
  report.rate = options.rate;
  report.loadavg_start = LoadAverage1();
  double server_cpu0 = 0, server_cpu1 = 0;
  int server_threads = 0;
  const bool have_pid =
      options.server_pid > 0 && ProcessCpu(options.server_pid, &server_cpu0, &server_threads);
  const double client_cpu0 = CpuSecondsSelf();
  ctx.start = Clock::now() + std::chrono::milliseconds(100);
  ctx.end = ctx.start + std::chrono::microseconds(static_cast<int64_t>(options.duration_s * 1e6));
  std::vector<SlotResult> results(n);
  std::vector<std::thread> threads;
  threads.reserve(n);
  for (int i = 0; i < n; ++i) {
    threads.emplace_back(
        [&, i] { RunSlot(ctx, i, clients[i].get(), std::move(firsts[i]), recs[i], &results[i]); });
  }

  // Progress while the schedule runs, then the end-of-schedule snapshot.
  if (options.progress) {
    for (Clock::time_point t = ctx.start + std::chrono::seconds(5); t < ctx.end;
         t += std::chrono::seconds(5)) {
      std::this_thread::sleep_until(t);
      std::fprintf(stderr, "[loadtest] N=%d: %.0f/%.0f s\n", n,
                   std::chrono::duration<double>(t - ctx.start).count(), options.duration_s);
    }
  }
  std::this_thread::sleep_until(ctx.end);
  Result<ServerStatusInfo> st = status_client->GetStatus(5.0);
  if (have_pid && ProcessCpu(options.server_pid, &server_cpu1, &server_threads)) {
    report.server_cpu.process_cpu_s = server_cpu1 - server_cpu0;
    report.server_cpu.process_threads = server_threads;
  }
  {
    std::lock_guard<std::mutex> lk(ctx.latch_mu);
    ctx.snapshot_taken = true;
  }
  ctx.latch_cv.notify_all();
  for (std::thread& t : threads) t.join();
  const Clock::time_point t_done = Clock::now();
  report.client_cpu_s = CpuSecondsSelf() - client_cpu0;
  report.loadavg_end = LoadAverage1();
  report.wall_s = std::chrono::duration<double>(t_done - ctx.start).count();
  if (report.server_cpu.process_cpu_s)
    report.server_cpu.process_cores = *report.server_cpu.process_cpu_s / options.duration_s;

  if (st.ok()) {
    for (const SessionStatusInfo& s : st->sessions) {
      if (s.client_name.rfind(ctx.name_prefix + "-", 0) != 0) continue;
      ++report.server_cpu.sessions_matched;
      report.server_cpu.estimator_cpu_s += s.cpu_seconds;
      report.server_cpu.frames_processed += s.frames_processed;
      if (s.age_seconds > 0) report.server_cpu.estimator_cores += s.cpu_seconds / s.age_seconds;
    }
    if (report.server_cpu.frames_processed > 0)
      report.server_cpu.estimator_ms_per_frame =
          1e3 * report.server_cpu.estimator_cpu_s /
          static_cast<double>(report.server_cpu.frames_processed);
  } else {
    report.error_messages.push_back("GetStatus at the end of the schedule failed: " +
                                    st.status().ToString());
  }

  // ---- merge ----
  std::vector<double> lat, slat, lag;
  int64_t bytes = 0;
  for (SlotResult& r : results) {
    lat.insert(lat.end(), r.latency_ms.begin(), r.latency_ms.end());
    slat.insert(slat.end(), r.server_latency_ms.begin(), r.server_latency_ms.end());
    lag.insert(lag.end(), r.send_lag_ms.begin(), r.send_lag_ms.end());
    report.frames_scheduled += r.frames_scheduled;
    report.frames_sent += r.frames_sent;
    report.poses_received += r.poses;
    report.poses_with_map_matches += r.poses_with_map_matches;
    report.server_frames_dropped += r.server_dropped;
    report.sessions_opened += r.sessions_opened;
    bytes += r.bytes_sent;
    for (const auto& [code, msg] : r.errors) {
      ++report.errors[StatusCodeName(code)];
      if (report.error_messages.size() < 10) report.error_messages.push_back(msg);
    }
  }
  report.latency = Summarize(std::move(lat));
  report.server_latency = Summarize(std::move(slat));
  report.send_lag = Summarize(std::move(lag));
  report.frames_without_pose = report.frames_scheduled - report.poses_received;
  report.drop_percent = report.frames_scheduled > 0
                            ? 100.0 * static_cast<double>(report.frames_without_pose) /
                                  static_cast<double>(report.frames_scheduled)
                            : 0.0;
  report.poses_per_s = static_cast<double>(report.poses_received) / options.duration_s;
  report.bytes_per_s = static_cast<double>(bytes) / options.duration_s;
  report.frames_per_s_scheduled = static_cast<double>(report.frames_scheduled) / options.duration_s;
  EvaluateRealTime(criteria, &report);
  if (options.progress) std::fprintf(stderr, "[loadtest] N=%d: %s\n", n, report.verdict.c_str());
  return report;
}

Result<int> FindMaxSessions(int cap, const std::function<Result<bool>(int)>& trial,
                            std::vector<int>* tried) {
  if (cap < 1)
    return InvalidArgumentError("find-max: the cap must be >= 1, got " + std::to_string(cap));
  int lo = 0;   // largest N known to hold
  int hi = -1;  // smallest N known to fail
  auto run = [&](int n) -> Result<bool> {
    if (tried) tried->push_back(n);
    return trial(n);
  };
  for (int n = 1;; n = std::min(2 * n, cap)) {
    NV_ASSIGN_OR_RETURN(bool ok, run(n));
    if (!ok) {
      hi = n;
      break;
    }
    lo = n;
    if (n == cap) return lo;
  }
  while (hi - lo > 1) {
    const int mid = lo + (hi - lo) / 2;
    NV_ASSIGN_OR_RETURN(bool ok, run(mid));
    if (ok) {
      lo = mid;
    } else {
      hi = mid;
    }
  }
  return lo;
}

Result<FindMaxReport> RunFindMax(const LoadTestOptions& options,
                                 std::shared_ptr<const LoadTestDataset> dataset,
                                 const RealTimeCriteria& criteria, int cap, double cooldown_s) {
  return RunFindMax(options, DatasetList{std::move(dataset)}, criteria, cap, cooldown_s);
}

Result<FindMaxReport> RunFindMax(const LoadTestOptions& options, const DatasetList& datasets,
                                 const RealTimeCriteria& criteria, int cap, double cooldown_s) {
  if (!(cooldown_s >= 0)) return InvalidArgumentError("--cooldown must be >= 0");
  FindMaxReport out;
  out.cap = cap;
  {
    NV_ASSIGN_OR_RETURN(std::unique_ptr<Client> c, Client::Connect(options.connect));
    Result<ServerStatusInfo> st = c->GetStatus(5.0);
    if (st.ok() && st->max_sessions > 0 && st->max_sessions < out.cap) {
      if (options.progress)
        std::fprintf(stderr,
                     "[loadtest] find-max: the server allows %d sessions; searching up to %d\n",
                     st->max_sessions, st->max_sessions);
      out.cap = st->max_sessions;
    }
  }
  bool first = true;
  Result<int> best = FindMaxSessions(out.cap, [&](int n) -> Result<bool> {
    if (!first && cooldown_s > 0)
      std::this_thread::sleep_for(
          std::chrono::microseconds(static_cast<int64_t>(cooldown_s * 1e6)));
    first = false;
    LoadTestOptions o = options;
    o.sessions = n;
    NV_ASSIGN_OR_RETURN(RunReport r, RunLoadTest(o, datasets, criteria));
    const bool held = r.holds_real_time;
    out.trials.push_back(std::move(r));
    return held;
  });
  if (!best.ok()) return best.status();
  out.max_sessions_holding = *best;
  return out;
}

}  // namespace nerfvins::client::loadtest
