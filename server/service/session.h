// One localization session: the state machine of a Localize stream, its
// bounded queues and its worker thread. Transport-independent: the gRPC
// reactor (localization_service.cc), the tests and the fuzzer drive it
// through the same calls.
//
// Reader side (the transport's read callbacks, one at a time):
//   OnMessage(msg)   validates the message against the stream so far and
//                    queues it; returns whether the transport may read on
//                    (kContinue), must wait for OnResumeReading (kPause: the
//                    queue is full = backpressure) or must stop reading (kStop).
//   OnInputEnded()   the client half-closed.
//   Cancel()         the client is gone (or a write failed).
// Worker side (a thread per session, or RunPendingWork() on the caller's
// thread in synchronous mode): opens the session (ResolveSessionOpen +
// SessionPipeline::Create), then consumes the queue in arrival order: IMU
// samples, frames (decoded here), the end.
// Writer side: PopOutgoing() hands the transport the next response.
//
// Queues and bounds (ServerOptions::queues):
//   * IMU: at most queues.imu_samples samples. When full the rest of the
//     current batch is held and reading pauses until the worker catches up:
//     IMU is never dropped and memory stays bounded (HTTP/2 flow control
//     pushes back on the client).
//   * Frames: at most queues.frames. When full, the oldest queued frame is
//     dropped (latest-wins) and counted (PoseEstimate.frames_dropped,
//     SessionEnded.frames_dropped) - unless the session is lossless, where
//     reading pauses instead and every frame is processed. A drop removes the
//     frame from the queue in O(1) (the queue is a list; the queued frames
//     are indexed by a deque of its iterators): nothing is left behind that
//     later frames would scan past.
//   * Responses: at most queues.responses. Predicted poses are skipped when
//     it is full. Otherwise (a client that does not read) limits.slow_reader
//     decides: "end" waits up to limits.slow_reader_timeout_s, then ends the
//     session with RESOURCE_EXHAUSTED; "drop_oldest" drops the oldest queued
//     pose (counted in SessionStats::poses_dropped) and never waits.
//
// Time limits (CheckTimeouts, called periodically by the SessionManager):
//   DEADLINE_EXCEEDED  no SessionOpen within limits.open_timeout_s of the
//                      stream's start; an open session that received no
//                      message for limits.idle_timeout_s (time paused by
//                      backpressure or spent opening does not count).
// Shutdown(status) ends the session but writes the responses already queued
// (drain) before the stream's final status.
//
// Validation on the reader side (each error ends only this stream):
//   INVALID_ARGUMENT     first message not SessionOpen; NaN/inf or physically
//                        impossible IMU values (conversions.h); a stamp outside
//                        +-kMaxAbsStampNs; a bad frame encoding or size (raw
//                        byte count, width/height vs the calibration); an empty
//                        message
//   FAILED_PRECONDITION  a second SessionOpen; a frame before any IMU sample or
//                        ahead of the IMU stream (its imu time t_cam +
//                        time_offset beyond the newest IMU sample by more than
//                        propagator.max_imu_extrapolation_s: the session is not
//                        ready for it; the arithmetic saturates, so no stamp
//                        overflows past the check); non-monotonic IMU or frame
//                        stamps (naming both stamps)
// and on the worker side: the SessionOpen resolution codes (session_factory.h),
// a calibration above limits.max_image_pixels (INVALID_ARGUMENT), undecodable
// or oversized JPEG/PNG bytes (INVALID_ARGUMENT, frame_decoder.h), estimator
// errors (their own code), INTERNAL for an exception.
//
// Logs and the status sent to the client: client text is capped and escaped
// (text.h), the message sent to the client has server paths scrubbed, and
// repeated per-session warnings (IMU gaps) are rate-limited with a count of
// those suppressed.
//
// Lifetime: the session holds its transport by shared_ptr until Detach();
// after Detach() returns the session makes no new transport calls. The worker
// is joined by Join() (or the destructor).
#pragma once

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <list>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>

#include "nerfvins/sdk/status.h"
#include "nerfvins/v1/localization.pb.h"
#include "server/sensor/types.h"
#include "server/service/session_factory.h"
#include "server/service/session_pipeline.h"
#include "server/service/text.h"

namespace spdlog {
class logger;
}

namespace nerfvins::service {

/// What a session asks of its transport. Calls come from the worker thread
/// or from inside OnMessage / Cancel, never while the session holds a lock;
/// the session keeps a reference while it calls, so a transport may be
/// released (e.g. by gRPC's OnDone) at any time.
class SessionTransport {
 public:
  virtual ~SessionTransport() = default;
  /// Responses are waiting (Session::PopOutgoing).
  virtual void OnOutgoing() = 0;
  /// The queues have room again: read the next message.
  virtual void OnResumeReading() = 0;
  /// The session is over. `drain`: write the queued responses first (false
  /// for cancellation and shutdown). Called once.
  virtual void OnFinish(const Status& status, bool drain) = 0;
};

/// Stamps (IMU and frames) must lie within +-2^62 ns (146 years), so that
/// no sum of a stamp and an offset or tolerance can overflow.
constexpr int64_t kMaxAbsStampNs = int64_t{1} << 62;

enum class SlowReaderPolicy { kEnd, kDropOldest };

struct SessionLimits {
  int frame_queue = 2;
  int imu_queue = 4000;
  int response_queue = 64;
  double open_timeout_s = 5.0;
  double idle_timeout_s = 60.0;
  SlowReaderPolicy slow_reader = SlowReaderPolicy::kEnd;
  double slow_reader_timeout_s = 10.0;
  int64_t max_image_pixels = int64_t{16} << 20;
};

/// SessionLimits from ServerOptions (queues + limits).
SessionLimits SessionLimitsFrom(const ServerOptions& options);

/// A snapshot for GetStatus.
struct SessionStats {
  std::string id;
  std::string client_name;
  std::string map_id;
  int frame_queue_depth = 0;
  int imu_queue_depth = 0;
  int queued_events = 0;  ///< everything queued for the worker (IMU, frames, the end)
  int64_t frames_processed = 0;
  int64_t frames_dropped = 0;
  int64_t predicted_poses_skipped = 0;
  int64_t poses_dropped = 0;  ///< limits.slow_reader = drop_oldest
  int64_t imu_samples_processed = 0;
  double cpu_seconds = 0;  ///< CPU time of the worker thread
  double age_seconds = 0;
  bool lossless = false;
};

enum class ReadAction { kContinue, kPause, kStop };

class Session {
 public:
  using Clock = std::chrono::steady_clock;

  /// `threaded` = false: no worker thread; the caller runs the work with
  /// RunPendingWork() (tests, the fuzzer).
  Session(std::string id, std::shared_ptr<const ServerResources> resources, SessionLimits limits,
          bool threaded = true);
  ~Session();
  Session(const Session&) = delete;
  Session& operator=(const Session&) = delete;

  const std::string& id() const { return id_; }

  void Attach(std::shared_ptr<SessionTransport> transport);
  /// After it returns the session makes no new transport calls.
  void Detach();

  // ---- reader side ---------------------------------------------------------
  ReadAction OnMessage(nerfvins::v1::ClientMessage&& msg,
                       Clock::time_point received = Clock::now());
  void OnInputEnded();
  /// The client is gone: stop the worker, finish with CANCELLED (no drain).
  void Cancel(const std::string& why);
  /// Server shutdown: stop the worker and finish with `status`, after the
  /// responses already queued (drain).
  void Shutdown(const Status& status);
  /// Ends the session with DEADLINE_EXCEEDED when a time limit passed (see
  /// the file comment). Returns whether it did.
  bool CheckTimeouts(Clock::time_point now = Clock::now());

  // ---- writer side ---------------------------------------------------------
  bool PopOutgoing(nerfvins::v1::ServerMessage* out);
  bool OutgoingEmpty() const;

  // ---- synchronous mode ------------------------------------------------------
  /// Runs the queued work on this thread until the queue is empty or the
  /// session ended (only when constructed with threaded = false).
  void RunPendingWork();

  SessionStats Stats() const;
  /// The session ended (OnFinish was issued).
  bool ended() const { return ended_.load(); }
  /// The final status (OK until ended).
  Status final_status() const;
  /// Joins the worker thread (idempotent).
  void Join();

 private:
  struct FrameItem {
    nerfvins::v1::Frame frame;
    Clock::time_point received;
  };
  struct Event {
    enum Kind { kImu, kFrame, kEnd } kind = kImu;
    ImuSample imu;
    std::shared_ptr<FrameItem> frame;
    std::string reason;
  };
  enum class Phase { kAwaitOpen, kOpening, kOpen, kEnding };

  // Reader-side validation (in_mu_ held).
  Status CheckImuBatch(const nerfvins::v1::ImuBatch& batch, std::vector<ImuSample>* out);
  Status CheckFrame(const nerfvins::v1::Frame& frame);
  // Moves held input into the queue while there is room; true if all went in.
  bool AdmitHeldLocked();
  // Queues an event (in_mu_ held); frames are indexed in frames_.
  void PushEventLocked(Event&& ev);

  void WorkerMain();
  /// Runs events; `blocking` waits for more, else returns when idle.
  void RunLoop(bool blocking);
  Status DoOpen();
  /// false: the session ended.
  bool ProcessEvent(Event& ev);
  bool ProcessImu(const ImuSample& s);
  bool ProcessFrame(FrameItem& item);
  /// Queues a response; blocks while the response queue is full (or skips
  /// when `droppable`). false if the session ended.
  bool Emit(nerfvins::v1::ServerMessage&& msg, bool droppable);
  /// Ends the session (first call wins): stops the worker, tells the transport.
  void End(const Status& status, bool drain);
  void UpdateCpuTime();

  const std::string id_;
  const std::shared_ptr<const ServerResources> resources_;
  const SessionLimits limits_;
  const bool threaded_;
  const Clock::time_point created_;
  std::shared_ptr<spdlog::logger> log_;

  std::shared_ptr<SessionTransport> transport() const;

  // Transport (transport_mu_).
  mutable std::mutex transport_mu_;
  std::shared_ptr<SessionTransport> transport_;

  // Input queue and reader state (in_mu_).
  mutable std::mutex in_mu_;
  std::condition_variable in_cv_;
  Phase phase_ = Phase::kAwaitOpen;
  std::optional<nerfvins::v1::SessionOpen> open_msg_;
  std::list<Event> events_;
  std::deque<std::list<Event>::iterator> frames_;  ///< the queued frames of events_, in order
  int imu_depth_ = 0;
  int frame_depth_ = 0;
  std::deque<ImuSample> held_imu_;         ///< the part of a batch that did not fit
  std::shared_ptr<FrameItem> held_frame_;  ///< lossless: a frame that did not fit
  bool read_paused_ = false;
  bool input_ended_ = false;
  Clock::time_point last_input_;  ///< the last message (or the end of a pause)
  std::optional<int64_t> last_imu_t_ns_;
  std::optional<int64_t> last_frame_t_ns_;
  // From the open (set by the worker before reading resumes).
  int frame_width_ = 0;
  int frame_height_ = 0;
  int64_t time_offset_ns_ = 0;
  int64_t imu_lead_tolerance_ns_ = 0;
  bool lossless_ = false;
  bool send_predicted_ = false;
  std::string client_name_;
  std::string map_id_;

  // Outbox (out_mu_).
  mutable std::mutex out_mu_;
  std::condition_variable out_cv_;
  std::deque<nerfvins::v1::ServerMessage> outbox_;

  // Worker-owned.
  std::unique_ptr<SessionPipeline> pipeline_;
  std::thread worker_;

  // Shared flags and counters.
  std::atomic<bool> ended_{false};
  mutable std::mutex status_mu_;
  Status final_status_;
  std::atomic<int64_t> frames_processed_{0};
  std::atomic<int64_t> frames_dropped_{0};
  std::atomic<int64_t> predicted_skipped_{0};
  std::atomic<int64_t> poses_dropped_{0};
  LogRateLimiter warn_limiter_{5, 10.0};  ///< per-session warnings: 5, then one per 10 s
  std::atomic<int64_t> imu_processed_{0};
  std::atomic<double> cpu_seconds_{0.0};
};

}  // namespace nerfvins::service
