// Helpers of the security probes (issue 17): the real nerfvins-server as a
// subprocess on loopback, its memory and CPU from /proc, and a "side"
// session that streams a normal sequence while the probes run and must get
// every one of its poses.
//
// NV_SECURITY_SERVER_EXE runs the probes against another server binary (e.g.
// the base build, to see them fail there); NV_SECURITY_LEGACY_CONFIG=1 then
// leaves the configuration keys that binary does not know out of the configs.
#pragma once

#include <grpcpp/grpcpp.h>

#include <atomic>
#include <chrono>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "nerfvins/v1/localization.grpc.pb.h"
#include "server/service/testing/synthetic_stream.h"
#include "tests/integration/service/process_util.h"

namespace nerfvins::security {

namespace pb = ::nerfvins::v1;

#if defined(__has_feature)
#if __has_feature(address_sanitizer) || __has_feature(thread_sanitizer)
#define NV_SECURITY_SANITIZED 1
#endif
#endif
#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
#define NV_SECURITY_SANITIZED 1
#endif

/// True in an ASan or TSan build (the server under test is built with the same
/// flags). Their allocators keep freed memory (ASan's quarantine holds 256 MiB
/// by default) and add shadow memory, so a sanitized server's RSS climbs by
/// hundreds of MiB before it levels off. The absolute RSS bounds of the probes
/// are those of a Release server and are checked by the Release suite; under a
/// sanitizer the probes check memory errors, races and that RSS stops growing.
#ifdef NV_SECURITY_SANITIZED
inline constexpr bool kSanitizedBuild = true;
#else
inline constexpr bool kSanitizedBuild = false;
#endif

std::string ServerExe();
/// The probes run against a server that predates issue 17's config keys.
bool Legacy();

/// A running nerfvins-server (waits for its port file).
class ServerProcess {
 public:
  /// `yaml`: the config (plugins stay inside the build tree).
  ServerProcess(const std::string& dir, const std::string& yaml,
                std::vector<std::string> extra_args = {});
  ~ServerProcess();
  bool up() const { return !address_.empty(); }
  const std::string& address() const { return address_; }
  int pid() const { return proc_->pid(); }
  bool Alive();
  std::string Log() const { return proc_->Log(); }
  service::testing::Subprocess& proc() { return *proc_; }
  /// /proc/<pid>/status VmHWM and VmRSS, KiB.
  long PeakRssKb() const;
  long RssKb() const;
  /// user + system CPU time, s.
  double CpuSeconds() const;

 private:
  std::unique_ptr<service::testing::Subprocess> proc_;
  std::string address_;
};

/// The base config of the probes' servers: loopback, the build tree's
/// plugins, info logs. `extra` is appended (new keys only when !Legacy()).
std::string BaseConfig(const std::string& extra = "", const std::string& legacy_extra = "");

std::shared_ptr<grpc::Channel> Channel(const std::string& address,
                                       const grpc::ChannelArguments& args = {});
std::unique_ptr<pb::Localization::Stub> Stub(const std::string& address);

/// A small stream (160x120, 10 Hz) for probes and the side session.
const service::testing::SyntheticStream& SmallStream();

/// A normal client on the side: streams SmallStream's frames (lossless,
/// paced) until Stop(), on its own connection; Finish() checks that it got a
/// pose for every frame it sent and ended OK.
class SideSession {
 public:
  explicit SideSession(const std::string& address, const std::string& token = "");
  ~SideSession();
  /// Stops sending, ends the session and waits for it; returns "" when every
  /// pose arrived and the stream ended OK, else what went wrong.
  std::string Finish();
  int frames_sent() const { return frames_sent_; }

 private:
  void Run();
  std::string address_;
  std::string token_;
  std::atomic<bool> stop_{false};
  std::atomic<int> frames_sent_{0};
  int poses_ = 0;
  grpc::Status status_;
  std::string error_;
  std::thread thread_;
};

/// A raw Localize stream that records what arrives (reader thread).
class Probe {
 public:
  explicit Probe(pb::Localization::Stub* stub, const std::string& token = "");
  ~Probe();
  bool Write(const pb::ClientMessage& m) { return stream_->Write(m); }
  bool Open(const pb::SessionOpen& open);
  /// Waits for the stream's end (closing our side first) and returns its status.
  grpc::Status Finish(std::chrono::milliseconds timeout = std::chrono::milliseconds(20000));
  bool WaitSessionInfo(std::chrono::milliseconds timeout);
  /// Waits until the server ended the stream (without closing our side).
  bool WaitEnded(std::chrono::milliseconds timeout);
  bool ended() const { return ended_; }
  int poses() const { return poses_; }
  void Cancel() { ctx_.TryCancel(); }

 private:
  grpc::ClientContext ctx_;
  std::unique_ptr<grpc::ClientReaderWriter<pb::ClientMessage, pb::ServerMessage>> stream_;
  std::thread reader_;
  std::atomic<bool> ended_{false};
  std::atomic<bool> info_{false};
  std::atomic<int> poses_{0};
  bool finished_ = false;
  grpc::Status status_;
};

/// Opens a session with `open` and returns how it ended (a probe that is
/// expected to be refused at open).
grpc::Status OpenAndFinish(const std::string& address, const pb::SessionOpen& open,
                           const std::string& token = "");

/// Opens a session (`open`, default MakeOpen(SmallStream())), sends the IMU
/// up to the first frame, then `frame`; returns how the stream ended.
grpc::Status SendFrameAfterImu(const std::string& address, const pb::Frame& frame,
                               const pb::SessionOpen* open = nullptr,
                               const std::string& token = "");

/// A PNG of `side` x `side` 16-bit grey zeros (a decompression bomb: a few
/// hundred KiB that decode to 2 side^2 bytes), made with zlib streaming.
std::string PngBomb(int side, int bit_depth);

/// Lines of `text` containing `needle`.
int CountLines(const std::string& text, const std::string& needle);

}  // namespace nerfvins::security
