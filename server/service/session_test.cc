// The session state machine without a network (synchronous mode).
#include "server/service/session.h"

#include <gtest/gtest.h>

#include <limits>

#include "server/service/testing/synthetic_stream.h"

namespace nerfvins::service {
namespace {

namespace pb = ::nerfvins::v1;
using testing::MakeDataMessages;
using testing::MakeOpen;
using testing::MakeSyntheticStream;
using testing::SyntheticStream;

class FakeTransport : public SessionTransport {
 public:
  explicit FakeTransport(Session* s) : session_(s) {}
  void OnOutgoing() override {
    if (hold) return;  // a client that does not read
    pb::ServerMessage m;
    while (session_->PopOutgoing(&m)) out.push_back(m);
  }
  bool hold = false;
  void OnResumeReading() override { ++resumes; }
  void OnFinish(const Status& s, bool) override {
    finished = true;
    status = s;
  }
  Session* session_;
  std::vector<pb::ServerMessage> out;
  int resumes = 0;
  bool finished = false;
  Status status;
};

std::shared_ptr<const ServerResources> Resources(ServerOptions o = {}) {
  o.plugins.host.use_env_path = false;
  Result<std::shared_ptr<const ServerResources>> r = PrepareServerResources(o);
  EXPECT_TRUE(r.ok()) << r.status().ToString();
  return *r;
}

struct Harness {
  explicit Harness(SessionLimits limits = {}, ServerOptions o = {})
      : session("t1", Resources(o), limits, /*threaded=*/false),
        transport(std::make_shared<FakeTransport>(&session)) {
    session.Attach(transport);
  }
  ~Harness() { session.Detach(); }
  ReadAction Send(pb::ClientMessage m) { return session.OnMessage(std::move(m)); }
  ReadAction Open(const pb::SessionOpen& open) {
    pb::ClientMessage m;
    *m.mutable_open() = open;
    ReadAction a = Send(m);
    session.RunPendingWork();
    return a;
  }
  int Count(pb::ServerMessage::MsgCase c) const {
    int n = 0;
    for (const auto& m : transport->out) n += m.msg_case() == c;
    return n;
  }
  Session session;
  std::shared_ptr<FakeTransport> transport;
};

testing::SyntheticStreamOptions Duration(double s) {
  testing::SyntheticStreamOptions o;
  o.duration_s = s;
  return o;
}

pb::ClientMessage EndMessage() {
  pb::ClientMessage m;
  m.mutable_end()->set_reason("done");
  return m;
}

void ExpectEnded(const Harness& h, StatusCode code, const std::string& needle) {
  ASSERT_TRUE(h.transport->finished);
  EXPECT_EQ(h.transport->status.code(), code) << h.transport->status.ToString();
  EXPECT_NE(h.transport->status.message().find(needle), std::string::npos)
      << h.transport->status.message();
}

TEST(Session, FullStreamGivesOnePosePerFrame) {
  SyntheticStream s = MakeSyntheticStream(Duration(1.5));
  Harness h;
  EXPECT_EQ(h.Open(MakeOpen(s)), ReadAction::kPause);
  EXPECT_EQ(h.transport->resumes, 1);
  ASSERT_FALSE(h.transport->out.empty());
  ASSERT_TRUE(h.transport->out[0].has_session_info());
  EXPECT_EQ(h.transport->out[0].session_info().session_id(), "t1");
  for (auto& m : MakeDataMessages(s)) {
    ASSERT_EQ(h.Send(m), ReadAction::kContinue);
    h.session.RunPendingWork();
  }
  EXPECT_EQ(h.Send(EndMessage()), ReadAction::kStop);
  h.session.RunPendingWork();
  ExpectEnded(h, StatusCode::kOk, "");
  EXPECT_EQ(h.Count(pb::ServerMessage::kPose), static_cast<int>(s.frame_t_ns.size()));
  ASSERT_TRUE(h.transport->out.back().has_ended());
  EXPECT_EQ(h.transport->out.back().ended().frames_processed(),
            static_cast<int64_t>(s.frame_t_ns.size()));
  EXPECT_EQ(h.transport->out.back().ended().frames_dropped(), 0);
  EXPECT_EQ(h.transport->out.back().ended().reason(), "done");
  const pb::PoseEstimate& p = h.transport->out[h.transport->out.size() - 2].pose();
  EXPECT_EQ(p.t_ns(), s.frame_t_ns.back());
  EXPECT_EQ(p.tracking_state(), pb::TRACKING);
  EXPECT_EQ(p.covariance_size(), 36);
  EXPECT_NEAR(p.t_world_imu().position().z(), 1.2, 0.05);  // at rest
  EXPECT_FALSE(p.has_t_map_imu());
  EXPECT_EQ(h.session.Stats().imu_samples_processed, static_cast<int64_t>(s.imu.size()));
}

TEST(Session, FirstMessageMustBeOpen) {
  Harness h;
  pb::ClientMessage m;
  m.mutable_imu();
  EXPECT_EQ(h.Send(m), ReadAction::kStop);
  ExpectEnded(h, StatusCode::kInvalidArgument,
              "first message of a Localize stream must be a SessionOpen, got imu");
}

TEST(Session, SecondOpenIsRefused) {
  SyntheticStream s = MakeSyntheticStream(Duration(0.5));
  Harness h;
  h.Open(MakeOpen(s));
  pb::ClientMessage m;
  *m.mutable_open() = MakeOpen(s);
  EXPECT_EQ(h.Send(m), ReadAction::kStop);
  ExpectEnded(h, StatusCode::kFailedPrecondition, "already open");
}

TEST(Session, NanImuIsInvalidArgument) {
  SyntheticStream s = MakeSyntheticStream(Duration(0.5));
  Harness h;
  h.Open(MakeOpen(s));
  pb::ClientMessage m;
  ToProto(s.imu[0], m.mutable_imu()->add_samples());
  ToProto(s.imu[1], m.mutable_imu()->add_samples());
  m.mutable_imu()->mutable_samples(1)->mutable_gyro()->set_y(
      std::numeric_limits<double>::quiet_NaN());
  EXPECT_EQ(h.Send(m), ReadAction::kStop);
  ExpectEnded(h, StatusCode::kInvalidArgument, "imu.samples[1].gyro.y must be finite");
}

TEST(Session, NonMonotonicStampsNameBoth) {
  SyntheticStream s = MakeSyntheticStream(Duration(0.5));
  {
    Harness h;
    h.Open(MakeOpen(s));
    pb::ClientMessage m;
    ToProto(s.imu[3], m.mutable_imu()->add_samples());
    ToProto(s.imu[2], m.mutable_imu()->add_samples());
    EXPECT_EQ(h.Send(m), ReadAction::kStop);
    ExpectEnded(h, StatusCode::kFailedPrecondition,
                "imu stamp " + std::to_string(s.imu[2].t_ns) +
                    " ns (imu.samples[1]) is before the previous imu stamp " +
                    std::to_string(s.imu[3].t_ns) + " ns");
  }
  {
    Harness h;
    h.Open(MakeOpen(s));
    std::vector<pb::ClientMessage> msgs = MakeDataMessages(s);
    int frames = 0;
    pb::Frame first;
    for (auto& m : msgs) {
      if (m.has_frame() && ++frames == 2) {
        pb::ClientMessage again;
        *again.mutable_frame() = first;  // the first frame's stamp again
        EXPECT_EQ(h.Send(again), ReadAction::kStop);
        break;
      }
      if (m.has_frame()) first = m.frame();
      h.Send(m);
      h.session.RunPendingWork();
    }
    ExpectEnded(h, StatusCode::kFailedPrecondition,
                "frame stamp " + std::to_string(s.frame_t_ns[0]) +
                    " ns is equal to the previous frame stamp " + std::to_string(s.frame_t_ns[0]) +
                    " ns");
  }
}

TEST(Session, FrameBeforeImuIsNotReady) {
  SyntheticStream s = MakeSyntheticStream(Duration(0.5));
  Harness h;
  h.Open(MakeOpen(s));
  pb::ClientMessage m;
  *m.mutable_frame() = testing::MakeFrame(s, 0);
  EXPECT_EQ(h.Send(m), ReadAction::kStop);
  ExpectEnded(h, StatusCode::kFailedPrecondition, "before any IMU sample");
}

TEST(Session, FrameAheadOfImuIsNotReady) {
  SyntheticStream s = MakeSyntheticStream(Duration(1.0));
  Harness h;
  h.Open(MakeOpen(s));
  pb::ClientMessage imu;
  ToProto(s.imu[0], imu.mutable_imu()->add_samples());
  h.Send(imu);
  pb::ClientMessage m;
  *m.mutable_frame() = testing::MakeFrame(s, 3);
  EXPECT_EQ(h.Send(m), ReadAction::kStop);
  ExpectEnded(h, StatusCode::kFailedPrecondition, "ahead of the IMU stream");
}

TEST(Session, WrongImageSizeIsInvalidArgument) {
  SyntheticStream s = MakeSyntheticStream(Duration(0.5));
  Harness h;
  h.Open(MakeOpen(s));
  auto msgs = MakeDataMessages(s);
  for (auto& m : msgs) {
    if (m.has_frame()) {
      m.mutable_frame()->set_width(100);
      EXPECT_EQ(h.Send(m), ReadAction::kStop);
      break;
    }
    h.Send(m);
  }
  ExpectEnded(h, StatusCode::kInvalidArgument,
              "image is 100x240, the session's calibration says 320x240");
}

TEST(Session, UndecodableJpegIsInvalidArgument) {
  SyntheticStream s = MakeSyntheticStream(Duration(0.5));
  Harness h;
  h.Open(MakeOpen(s));
  for (auto& m : MakeDataMessages(s, 8, pb::Frame::JPEG)) {
    if (m.has_frame()) m.mutable_frame()->set_data("garbage bytes");
    h.Send(m);
    h.session.RunPendingWork();
    if (h.transport->finished) break;
  }
  ExpectEnded(h, StatusCode::kInvalidArgument, "cannot decode the JPEG");
}

TEST(Session, OpenErrors) {
  SyntheticStream s = MakeSyntheticStream(Duration(0.5));
  {
    Harness h;
    pb::SessionOpen open = MakeOpen(s);
    open.set_calibration_name("nope");
    h.Open(open);
    ExpectEnded(h, StatusCode::kNotFound, "unknown calibration name 'nope'");
  }
  {
    Harness h;
    pb::SessionOpen open = MakeOpen(s);
    open.set_preset("fast");
    h.Open(open);
    ExpectEnded(h, StatusCode::kNotFound, "unknown estimator preset 'fast'");
  }
  {
    Harness h;
    pb::SessionOpen open = MakeOpen(s);
    open.set_map_id("room");
    ToProto(Sim3d(), open.mutable_t_map_world());
    h.Open(open);
    ExpectEnded(h, StatusCode::kNotFound, "unknown map 'room'");
  }
  {
    Harness h;
    pb::SessionOpen open = MakeOpen(s);
    open.mutable_calibration()->mutable_camera()->set_fy(-1);
    h.Open(open);
    ExpectEnded(h, StatusCode::kInvalidArgument, "open.calibration.camera");
  }
  {
    Harness h;
    pb::SessionOpen open = MakeOpen(s);
    open.set_estimator_overrides_yaml("tracker: {num_featurs: 10}");
    h.Open(open);
    ExpectEnded(h, StatusCode::kInvalidArgument, "tracker.num_featurs");
  }
  {
    Harness h;
    pb::SessionOpen open = MakeOpen(s);
    open.clear_calibration();
    h.Open(open);
    ExpectEnded(h, StatusCode::kInvalidArgument, "a calibration is required");
  }
}

TEST(Session, EstimatorOverridesApply) {
  SyntheticStream s = MakeSyntheticStream(Duration(0.5));
  Harness h;
  pb::SessionOpen open = MakeOpen(s);
  open.set_estimator_overrides_yaml("tracker: {num_features: 40}\nstate: {max_clones: 5}");
  h.Open(open);
  // state.max_clones is not on the default list of keys clients may set.
  ExpectEnded(h, StatusCode::kInvalidArgument, "state.max_clones = 5: clients may not set");
}

TEST(Session, EstimatorOverridesApplyWhereAllowed) {
  SyntheticStream s = MakeSyntheticStream(Duration(0.5));
  ServerOptions o;
  o.client_overrides.allowed_keys = {"tracker.*", "state.max_clones"};
  Harness h({}, o);
  pb::SessionOpen open = MakeOpen(s);
  open.set_estimator_overrides_yaml("tracker: {num_features: 40}\nstate: {max_clones: 5}");
  h.Open(open);
  EXPECT_FALSE(h.transport->finished) << h.transport->status.ToString();
  for (auto& m : MakeDataMessages(s)) {
    h.Send(m);
    h.session.RunPendingWork();
  }
  ASSERT_GT(h.Count(pb::ServerMessage::kPose), 0);
  for (const auto& m : h.transport->out) {
    if (m.has_pose()) {
      EXPECT_LE(m.pose().num_features(), 40);
    }
  }
}

TEST(Session, LatestWinsDropsOldFramesButNoImu) {
  SyntheticStream s = MakeSyntheticStream(Duration(2.0));
  SessionLimits limits;
  limits.frame_queue = 2;
  Harness h(limits);
  h.Open(MakeOpen(s));
  // Everything arrives before the worker runs: only the newest frames survive.
  for (auto& m : MakeDataMessages(s)) {
    ASSERT_EQ(h.Send(m), ReadAction::kContinue);
    EXPECT_LE(h.session.Stats().frame_queue_depth, 2);
  }
  const int64_t n = static_cast<int64_t>(s.frame_t_ns.size());
  EXPECT_EQ(h.session.Stats().frames_dropped, n - 2);
  h.Send(EndMessage());
  h.session.RunPendingWork();
  ExpectEnded(h, StatusCode::kOk, "");
  EXPECT_EQ(h.Count(pb::ServerMessage::kPose), 2);
  EXPECT_EQ(h.transport->out.back().ended().frames_dropped(), n - 2);
  EXPECT_EQ(h.session.Stats().imu_samples_processed, static_cast<int64_t>(s.imu.size()));
  // The poses report the drops so far.
  for (const auto& m : h.transport->out) {
    if (m.has_pose()) {
      EXPECT_EQ(m.pose().frames_dropped(), n - 2);
    }
  }
}

TEST(Session, ImuBackpressurePausesAndNeverDrops) {
  SyntheticStream s = MakeSyntheticStream(Duration(1.0));
  SessionLimits limits;
  limits.imu_queue = 16;
  Harness h(limits);
  h.Open(MakeOpen(s));
  const int resumes_after_open = h.transport->resumes;
  pb::ClientMessage big;
  for (int i = 0; i < 50; ++i) ToProto(s.imu[i], big.mutable_imu()->add_samples());
  EXPECT_EQ(h.Send(big), ReadAction::kPause);
  EXPECT_EQ(h.session.Stats().imu_queue_depth, 16);
  h.session.RunPendingWork();  // drains, admitting the held samples as room frees
  EXPECT_EQ(h.transport->resumes, resumes_after_open + 1);
  EXPECT_EQ(h.session.Stats().imu_samples_processed, 50);
  EXPECT_EQ(h.session.Stats().imu_queue_depth, 0);
}

TEST(Session, LosslessPausesInsteadOfDropping) {
  SyntheticStream s = MakeSyntheticStream(Duration(2.0));
  SessionLimits limits;
  limits.frame_queue = 1;
  Harness h(limits);
  pb::SessionOpen open = MakeOpen(s);
  open.set_lossless(true);
  h.Open(open);
  ASSERT_TRUE(h.transport->out[0].session_info().lossless());
  int pauses = 0;
  for (auto& m : MakeDataMessages(s)) {
    if (h.Send(m) == ReadAction::kPause) {
      ++pauses;
      h.session.RunPendingWork();
    }
    EXPECT_LE(h.session.Stats().frame_queue_depth, 1);
  }
  h.Send(EndMessage());
  h.session.RunPendingWork();
  ExpectEnded(h, StatusCode::kOk, "");
  EXPECT_GT(pauses, 0);
  EXPECT_EQ(h.session.Stats().frames_dropped, 0);
  EXPECT_EQ(h.Count(pb::ServerMessage::kPose), static_cast<int>(s.frame_t_ns.size()));
}

TEST(Session, LosslessNeedsServerPermission) {
  SyntheticStream s = MakeSyntheticStream(Duration(0.5));
  ServerOptions o;
  o.allow_client_lossless = false;
  Harness h({}, o);
  pb::SessionOpen open = MakeOpen(s);
  open.set_lossless(true);
  h.Open(open);
  ASSERT_TRUE(h.transport->out[0].has_session_info());
  EXPECT_FALSE(h.transport->out[0].session_info().lossless());
}

TEST(Session, PredictedPosesAtImuRate) {
  SyntheticStream s = MakeSyntheticStream(Duration(1.0));
  Harness h;
  pb::SessionOpen open = MakeOpen(s);
  open.set_send_predicted_poses(true);
  h.Open(open);
  for (auto& m : MakeDataMessages(s)) {
    h.Send(m);
    h.session.RunPendingWork();
  }
  // One per IMU sample once the filter runs (from the initial state on).
  EXPECT_GE(h.Count(pb::ServerMessage::kPredictedPose), static_cast<int>(s.imu.size()) - 2);
  for (const auto& m : h.transport->out) {
    if (m.has_predicted_pose()) {
      EXPECT_NEAR(m.predicted_pose().t_world_imu().position().z(), 1.2, 0.05);
    }
  }
}

TEST(Session, CancelEndsWithoutDrain) {
  SyntheticStream s = MakeSyntheticStream(Duration(0.5));
  Harness h;
  h.Open(MakeOpen(s));
  h.session.Cancel("client gone");
  ExpectEnded(h, StatusCode::kCancelled, "client gone");
  EXPECT_TRUE(h.session.ended());
  pb::ClientMessage m;
  m.mutable_imu();
  EXPECT_EQ(h.Send(m), ReadAction::kStop);
}

// ---- issue 17: one client must never crash, lock or starve the server ----

// Finding 4: every dropped frame used to leave a tombstone in the queue that
// later frames scanned past; a client sending frames 1 ns apart (always
// within the IMU tolerance) grew the queue without bound while the worker
// was stalled.
TEST(Session, DroppedFramesLeaveNothingBehind) {
  SyntheticStream s = MakeSyntheticStream(Duration(0.5));
  SessionLimits limits;
  limits.frame_queue = 2;
  Harness h(limits);
  h.Open(MakeOpen(s));
  pb::ClientMessage imu;
  ToProto(s.imu[0], imu.mutable_imu()->add_samples());
  ASSERT_EQ(h.Send(imu), ReadAction::kContinue);
  pb::Frame f = testing::MakeFrame(s, 0);
  for (int i = 0; i < 20000; ++i) {
    pb::ClientMessage m;
    *m.mutable_frame() = f;
    m.mutable_frame()->set_t_ns(s.imu[0].t_ns - 5'000'000 + i);  // within the 10 ms tolerance
    ASSERT_EQ(h.Send(m), ReadAction::kContinue) << i << " " << h.transport->status.ToString();
  }
  const SessionStats st = h.session.Stats();
  EXPECT_EQ(st.frames_dropped, 20000 - 2);
  EXPECT_EQ(st.frame_queue_depth, 2);
  EXPECT_LE(st.queued_events, 3) << "dropped frames must not stay queued";
}

// Finding 3: a stream that never opens, or goes idle, loses its slot.
TEST(Session, OpenDeadlineAndIdleTimeout) {
  SyntheticStream s = MakeSyntheticStream(Duration(0.5));
  SessionLimits limits;
  limits.open_timeout_s = 5;
  limits.idle_timeout_s = 60;
  {
    Harness h(limits);
    const auto t0 = Session::Clock::now();
    EXPECT_FALSE(h.session.CheckTimeouts(t0 + std::chrono::seconds(4)));
    EXPECT_TRUE(h.session.CheckTimeouts(t0 + std::chrono::seconds(6)));
    ExpectEnded(h, StatusCode::kDeadlineExceeded, "no SessionOpen within 5 s");
  }
  {
    Harness h(limits);
    h.Open(MakeOpen(s));
    const auto t0 = Session::Clock::now();
    EXPECT_FALSE(h.session.CheckTimeouts(t0 + std::chrono::seconds(30)));
    EXPECT_FALSE(h.transport->finished);
    EXPECT_TRUE(h.session.CheckTimeouts(t0 + std::chrono::seconds(61)));
    ExpectEnded(h, StatusCode::kDeadlineExceeded, "idle session is closed");
  }
}

// Finding 10: stamps near the int64 limits cannot wrap around the checks.
TEST(Session, StampArithmeticCannotOverflow) {
  SyntheticStream s = MakeSyntheticStream(Duration(0.5));
  for (const int64_t t : {std::numeric_limits<int64_t>::max(), int64_t{9'000'000'000'000'000'000},
                          std::numeric_limits<int64_t>::min()}) {
    Harness h;
    h.Open(MakeOpen(s));
    pb::ClientMessage imu;
    ToProto(s.imu[0], imu.mutable_imu()->add_samples());
    h.Send(imu);
    pb::ClientMessage m;
    *m.mutable_frame() = testing::MakeFrame(s, 0);
    m.mutable_frame()->set_t_ns(t);
    EXPECT_EQ(h.Send(m), ReadAction::kStop) << t;
    ExpectEnded(h, StatusCode::kInvalidArgument, "out of range");
  }
  // The largest accepted stamp, far ahead of the IMU: not ready.
  Harness h;
  h.Open(MakeOpen(s));
  pb::ClientMessage imu;
  ToProto(s.imu[0], imu.mutable_imu()->add_samples());
  h.Send(imu);
  pb::ClientMessage m;
  *m.mutable_frame() = testing::MakeFrame(s, 0);
  m.mutable_frame()->set_t_ns(kMaxAbsStampNs);
  EXPECT_EQ(h.Send(m), ReadAction::kStop);
  ExpectEnded(h, StatusCode::kFailedPrecondition, "ahead of the IMU stream");
}

TEST(Session, PhysicallyImpossibleValuesAreRefused) {
  SyntheticStream s = MakeSyntheticStream(Duration(0.5));
  {
    Harness h;
    pb::SessionOpen open = MakeOpen(s);
    open.mutable_calibration()->mutable_camera()->set_fx(1e-300);
    h.Open(open);
    ExpectEnded(h, StatusCode::kInvalidArgument,
                "open.calibration.camera.fx must be in [1, 1000000] px");
  }
  {
    Harness h;
    h.Open(MakeOpen(s));
    pb::ClientMessage m;
    ToProto(s.imu[0], m.mutable_imu()->add_samples());
    m.mutable_imu()->mutable_samples(0)->mutable_accel()->set_z(1e300);
    EXPECT_EQ(h.Send(m), ReadAction::kStop);
    ExpectEnded(h, StatusCode::kInvalidArgument,
                "imu.samples[0].accel.z must be finite and within");
  }
  {
    ServerOptions o;
    o.limits.max_image_pixels = 100 * 100;
    Harness h(SessionLimitsFrom(o), o);
    h.Open(MakeOpen(s));
    ExpectEnded(h, StatusCode::kInvalidArgument, "above this server's limits.max_image_pixels");
  }
}

// Finding 4: a client that never reads. "end": the session ends after the
// stall timeout; "drop_oldest": the oldest poses go and the worker goes on.
TEST(Session, SlowReaderPolicies) {
  SyntheticStream s = MakeSyntheticStream(Duration(1.0));
  const int frames = static_cast<int>(s.frame_t_ns.size());
  {
    SessionLimits limits;
    limits.response_queue = 4;
    limits.frame_queue = 1000;
    limits.slow_reader = SlowReaderPolicy::kEnd;
    limits.slow_reader_timeout_s = 0.2;
    Harness h(limits);
    h.transport->hold = true;
    h.Open(MakeOpen(s));
    for (auto& m : MakeDataMessages(s)) {
      if (h.Send(m) == ReadAction::kStop) break;
    }
    h.session.RunPendingWork();
    ExpectEnded(h, StatusCode::kResourceExhausted, "the client read no response for 0.2 s");
  }
  {
    SessionLimits limits;
    limits.response_queue = 4;
    limits.frame_queue = 1000;
    limits.slow_reader = SlowReaderPolicy::kDropOldest;
    Harness h(limits);
    h.transport->hold = true;
    h.Open(MakeOpen(s));
    for (auto& m : MakeDataMessages(s)) ASSERT_EQ(h.Send(m), ReadAction::kContinue);
    h.session.RunPendingWork();
    EXPECT_FALSE(h.transport->finished);
    EXPECT_EQ(h.session.Stats().frames_processed, frames);
    // SessionInfo + 3 poses fit; the other poses were dropped, oldest first.
    EXPECT_EQ(h.session.Stats().poses_dropped, frames - 3);
    h.transport->hold = false;
    h.transport->OnOutgoing();
    ASSERT_EQ(h.Count(pb::ServerMessage::kPose), 3);
    EXPECT_EQ(h.transport->out.back().pose().t_ns(), s.frame_t_ns.back());
  }
}

TEST(Session, ClientTextIsCappedAndEscaped) {
  SyntheticStream s = MakeSyntheticStream(Duration(0.5));
  Harness h;
  pb::SessionOpen open = MakeOpen(s);
  open.set_client_name("evil\n[2026-01-01 00:00:00.000] [server] [info] forged line" +
                       std::string(5000, 'x'));
  h.Open(open);
  const std::string name = h.session.Stats().client_name;
  EXPECT_EQ(name.find('\n'), std::string::npos);
  EXPECT_NE(name.find("evil\\n"), std::string::npos) << name;
  EXPECT_LT(name.size(), 200u);
  pb::ClientMessage end;
  end.mutable_end()->set_reason(std::string(1 << 20, 'r'));
  h.Send(end);
  h.session.RunPendingWork();
  ASSERT_TRUE(h.transport->out.back().has_ended());
  EXPECT_LT(h.transport->out.back().ended().reason().size(), 300u);
}

}  // namespace
}  // namespace nerfvins::service
