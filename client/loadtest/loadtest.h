// Open-loop load test of a nerfvins-server: `nerfvins-client loadtest`.
//
// N concurrent sessions each stream a recorded ASL dataset (the simulator's
// output or EuRoC) at the sensor rate. The schedule is fixed in advance and
// never waits for responses (open loop): a sample with sensor stamp t is due
// on the wall clock at
//
//     scheduled(t) = pass_start + (t - t_first_imu) / rate,
//
// IMU samples go out in small batches (imu_batch samples; all samples due at
// a wake-up are flushed then), frames at their own scheduled time (a frame's
// stamp is converted to the IMU clock, t_imu = t_cam + time_offset, so it
// follows the IMU samples up to its time). A push that blocks under server
// backpressure delays the pushes behind it; their latency still counts from
// their scheduled time.
//
// Latency (avoiding coordinated omission, G. Tene, "How NOT to measure
// latency"): for each frame, from its SCHEDULED send time to the receipt of
// its PoseEstimate (matched by the camera stamp) on the client. A frame that
// gets no pose at all (dropped by the server's latest-wins queue, or lost
// with its session) is counted as a drop, never as a latency sample.
//
// Sessions, datasets, passes and staggering:
//   * with K datasets (several --dataset), session i streams dataset i mod K
//     (each with its own calibration, initial state and schedule), so N
//     devices replay different recordings instead of one in lock-step;
//   * all N sessions are opened before the clock starts; session i starts
//     its schedule at start + i * frame_period / N (deterministic phases
//     spread over one frame period, as independent devices would be);
//   * a dataset longer than the duration is cropped; a shorter one is
//     replayed in passes: the session is closed at the end of the dataset and
//     a new one is opened for the next pass (a device reconnecting), so the
//     estimator never sees a jump in the data; the next pass is due one frame
//     period after the previous pass's last event, and the open counts in the
//     latency of its first frames through the schedule.
//
// "Holds real time" (HoldsRealTime(), printed by --help and in the JSON):
// a run of N sessions holds real time iff
//   (1) no session ended with an error (every stream ends OK and every
//       scheduled frame was sent),
//   (2) p99 of the frame->pose latency <= max_p99_ms, and
//   (3) frames without a pose <= max_drop_percent of the frames scheduled.
// Find-max (FindMaxSessions): N = 1, 2, 4, ... until a run fails or the cap
// is reached, then bisection between the last N that held and the first that
// did not; the result is the largest N that held (0 if N = 1 failed). It
// assumes that holding real time is monotone in N; every trial is reported.
#pragma once

#include <chrono>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <unordered_map>
#include <vector>

#include "nerfvins/client.h"
#include "nerfvins/sdk/status.h"
#include "server/sensor/types.h"

namespace nerfvins::client::loadtest {

// ---------------------------------------------------------------------------
// The dataset, loaded and encoded once, shared read-only by every session.
// ---------------------------------------------------------------------------

enum class WireEncoding { kJpeg, kRaw };
/// "jpeg" | "raw".
const char* WireEncodingName(WireEncoding e);
Result<WireEncoding> ParseWireEncoding(const std::string& name);

struct DatasetOptions {
  /// The folder holding mav0/ (or mav0 itself).
  std::string dir;
  /// Kalibr camchain YAML; "" = <dir>/kalibr_imucam_chain.yaml (the simulator's).
  std::string camchain;
  /// Kalibr IMU YAML; "" = <dir>/kalibr_imu_chain.yaml.
  std::string imu_yaml;
  /// Camera of the camchain.
  std::string camera = "cam0";
  /// Frames on the wire: JPEG (quality jpeg_quality) or raw (MONO8 / RGB8).
  WireEncoding encoding = WireEncoding::kJpeg;
  int jpeg_quality = 90;  ///< [1, 100]
  /// Convert the frames to grey before encoding (else as stored: grey or RGB).
  bool gray = false;
  /// Keep only the first max_duration_s seconds of the dataset (<= 0: all).
  double max_duration_s = 0;
  /// Initial state: "gt" = the ground-truth state at the imu time of the
  /// first frame (the first ground-truth sample at or after it: the choice of
  /// `nerfvins-client stream --init gt`); "static" = none (the server
  /// initializes from the IMU at rest).
  std::string init = "gt";

  Status Validate() const;
};

struct EncodedFrame {
  int64_t t_ns = 0;        ///< camera clock
  FrameData data;          ///< encoded once; the same bytes go to every session
  int64_t wire_bytes = 0;  ///< serialized ClientMessage size (protobuf bytes)
};

struct LoadTestDataset {
  std::string dir;
  CameraCalibration camera;
  ImuNoise imu_noise;
  std::vector<ImuSample> imu;
  std::vector<EncodedFrame> frames;
  std::optional<InitialState> initial_state;
  int64_t t0_ns = 0;                  ///< first IMU stamp (imu clock): the schedule origin
  int64_t span_ns = 0;                ///< last event - first IMU stamp
  double frame_rate_hz = 0;           ///< from the frame stamps
  double imu_rate_hz = 0;             ///< from the IMU stamps
  int64_t imu_sample_wire_bytes = 0;  ///< protobuf bytes per IMU sample in a batch
};

/// Reads and encodes the dataset (progress on stderr when `progress`).
/// Errors name the file / line / frame.
Result<std::shared_ptr<const LoadTestDataset>> LoadDataset(const DatasetOptions& options,
                                                           bool progress = true);

/// The datasets of a run: session i streams datasets[i % size()].
using DatasetList = std::vector<std::shared_ptr<const LoadTestDataset>>;

// ---------------------------------------------------------------------------
// The open-loop schedule shared by every session (built once per run).
// ---------------------------------------------------------------------------

/// One wake-up of a session's sender: IMU samples [imu_begin, imu_end) of the
/// dataset, then frame `frame` (-1 = none), due offset_ns after the pass start.
struct ScheduleStep {
  int64_t offset_ns = 0;
  int imu_begin = 0;
  int imu_end = 0;
  int frame = -1;
};

struct Schedule {
  /// Non-decreasing offsets; every IMU sample exactly once and in order;
  /// a frame comes after every IMU sample with t_imu <= its imu time (and
  /// before the later ones); a step without a frame holds imu_batch samples
  /// (the last one possibly fewer).
  std::vector<ScheduleStep> steps;
  std::vector<int64_t> frame_offset_ns;            ///< per frame: its scheduled offset
  std::unordered_map<int64_t, int> frame_of_t_ns;  ///< camera stamp -> frame index
  int64_t frame_period_ns = 0;                     ///< 1 / (frame rate * rate)
  int64_t pass_period_ns = 0;  ///< last step + one frame period: the next pass starts there
};

/// offset(t_imu) = (t_imu - t0) / rate, rounded to ns.
Schedule BuildSchedule(const LoadTestDataset& dataset, int imu_batch, double rate);

// ---------------------------------------------------------------------------
// Statistics and the real-time criterion (pure functions, unit tested).
// ---------------------------------------------------------------------------

/// Nearest-rank percentile of ascending `sorted` values: the smallest value
/// such that at least q percent of the values are <= it; q in [0, 100].
/// NaN for an empty vector.
double Percentile(const std::vector<double>& sorted, double q);

struct LatencySummary {
  int64_t count = 0;
  double p50 = 0, p90 = 0, p95 = 0, p99 = 0, max = 0, mean = 0;  ///< ms
};
/// Sorts `values_ms` and summarizes them (all NaN when empty).
LatencySummary Summarize(std::vector<double> values_ms);

struct RealTimeCriteria {
  /// Condition (2): p99 of the frame->pose latency, ms. > 0.
  double max_p99_ms = 50.0;
  /// Condition (3): frames without a pose, percent of the frames scheduled. [0, 100].
  double max_drop_percent = 1.0;
  Status Validate() const;
};

/// The definition printed by --help and written to the JSON.
std::string RealTimeDefinition(const RealTimeCriteria& criteria);

// ---------------------------------------------------------------------------
// One run.
// ---------------------------------------------------------------------------

struct LoadTestOptions {
  ConnectOptions connect;
  /// Concurrent sessions, [1, 4096].
  int sessions = 1;
  /// Seconds of schedule per session (the run lasts this long plus the
  /// opens and the drain). > 0.
  double duration_s = 30.0;
  /// Playback rate: 1 = real time (the sensor rate); 2 = twice as fast. (0, 100].
  double rate = 1.0;
  /// IMU samples per message (all due samples are sent at each wake-up). [1, 1000].
  int imu_batch = 10;
  /// Estimator preset ("" = the server's default) and client_name prefix.
  std::string preset;
  /// Map id: every session is a map session (NeRF-VINS map updates) with the
  /// map frame = the dataset's ground-truth world (initial state in map
  /// coordinates, else T_map_world = identity). "" = VIO only.
  std::string map_id;
  std::string client_name = "nerfvins-loadtest";
  /// Ask for lossless sessions (backpressure instead of drops).
  bool lossless = false;
  /// After the schedule ends, how long a session waits for the poses of its
  /// last frames before it closes, s. [0, 600].
  double drain_timeout_s = 5.0;
  /// Linux: pid of a local nerfvins-server whose CPU time (/proc/<pid>/stat)
  /// is reported; 0 = none.
  int server_pid = 0;
  /// Progress lines on stderr.
  bool progress = true;

  Status Validate() const;
};

/// Server-side CPU of the sessions alive at the end of the schedule (from
/// GetStatus, matched by client_name), and of the whole server process.
struct ServerCpu {
  int sessions_matched = 0;
  double estimator_cpu_s = 0;    ///< sum of SessionStatus.cpu_seconds
  int64_t frames_processed = 0;  ///< sum of SessionStatus.frames_processed
  double estimator_ms_per_frame = 0;
  double estimator_cores = 0;           ///< estimator_cpu_s / mean session age
  std::optional<double> process_cpu_s;  ///< --server-pid: utime + stime over the run
  std::optional<double> process_cores;
  std::optional<int> process_threads;
};

struct RunReport {
  int sessions = 0;
  double duration_s = 0;
  double rate = 1;
  double wall_s = 0;            ///< clock start to the last session closed
  int64_t sessions_opened = 0;  ///< including re-opens for later passes
  int64_t frames_scheduled = 0;
  int64_t frames_sent = 0;
  int64_t poses_received = 0;  ///< poses matched to a frame sent in this run
  /// Map sessions: of those, the poses whose frame fused map matches.
  int64_t poses_with_map_matches = 0;
  int64_t frames_without_pose = 0;
  /// Server-reported drops: sum over sessions of the last PoseEstimate's (or
  /// SessionEnded's) frames_dropped.
  int64_t server_frames_dropped = 0;
  double drop_percent = 0;        ///< frames_without_pose / frames_scheduled * 100
  LatencySummary latency;         ///< scheduled send -> pose receipt (the criterion)
  LatencySummary server_latency;  ///< PoseEstimate.latency_ms (server receipt -> pose sent)
  LatencySummary send_lag;        ///< frame push completed - scheduled (client/transport lag)
  double poses_per_s = 0;         ///< poses_received / duration_s
  double bytes_per_s = 0;         ///< protobuf bytes of frames + IMU / duration_s
  double frames_per_s_scheduled = 0;
  /// Errors by gRPC status code name ("UNAVAILABLE": 2).
  std::map<std::string, int64_t> errors;
  std::vector<std::string> error_messages;  ///< the first few, for the report
  ServerCpu server_cpu;
  double client_cpu_s = 0;                    ///< this process, user + system, over the run
  double loadavg_start = 0, loadavg_end = 0;  ///< /proc/loadavg (1 min)
  bool holds_real_time = false;
  std::string verdict;  ///< why it holds / fails ("p99 63.1 ms > 50 ms")
};

/// Decides conditions (1)-(3) and fills holds_real_time + verdict.
void EvaluateRealTime(const RealTimeCriteria& criteria, RunReport* report);

/// Runs one load test; session i streams datasets[i % datasets.size()].
/// Fails only for bad options, an empty or frameless dataset, or when the
/// server cannot be reached at all; errors of individual sessions are
/// counted in the report.
Result<RunReport> RunLoadTest(const LoadTestOptions& options, const DatasetList& datasets,
                              const RealTimeCriteria& criteria);
/// The same with one dataset for every session.
Result<RunReport> RunLoadTest(const LoadTestOptions& options,
                              std::shared_ptr<const LoadTestDataset> dataset,
                              const RealTimeCriteria& criteria);

// ---------------------------------------------------------------------------
// Find-max.
// ---------------------------------------------------------------------------

struct FindMaxReport {
  int max_sessions_holding = 0;   ///< largest N that held real time (0: none)
  int cap = 0;                    ///< the search's upper bound
  std::vector<RunReport> trials;  ///< in the order they ran
};

/// The search alone over a trial function (returns whether N held), for
/// tests: doubling from 1 up to `cap`, then bisection.
Result<int> FindMaxSessions(int cap, const std::function<Result<bool>(int)>& trial,
                            std::vector<int>* tried = nullptr);

/// Runs the search with real load tests (options.sessions is ignored; `cap`
/// also limited by the server's max_sessions). `cooldown_s` between trials.
Result<FindMaxReport> RunFindMax(const LoadTestOptions& options, const DatasetList& datasets,
                                 const RealTimeCriteria& criteria, int cap, double cooldown_s);
Result<FindMaxReport> RunFindMax(const LoadTestOptions& options,
                                 std::shared_ptr<const LoadTestDataset> dataset,
                                 const RealTimeCriteria& criteria, int cap, double cooldown_s);

// ---------------------------------------------------------------------------
// Output.
// ---------------------------------------------------------------------------

/// The readable table (one row per run) plus the error and CPU lines.
std::string FormatTable(const std::vector<RunReport>& runs, const RealTimeCriteria& criteria);
/// JSON text: {"tool", "definition", "criteria", "config" (with one entry
/// per dataset in "datasets"), "runs": [...], and "find_max" when given}.
std::string ToJson(const std::vector<RunReport>& runs, const RealTimeCriteria& criteria,
                   const LoadTestOptions& options, const DatasetList& datasets,
                   const std::optional<FindMaxReport>& find_max);
std::string ToJson(const std::vector<RunReport>& runs, const RealTimeCriteria& criteria,
                   const LoadTestOptions& options, const LoadTestDataset& dataset,
                   const std::optional<FindMaxReport>& find_max);

}  // namespace nerfvins::client::loadtest
