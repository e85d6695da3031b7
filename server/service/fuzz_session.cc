// libFuzzer target: arbitrary bytes as a sequence of serialized ClientMessages
// driven through the session state machine (validation, dispatch, open
// resolution, frame decoding and the estimator) without a network.
//
// Input format: a flags byte, then repeated [varint length][ClientMessage
// bytes]. Flags: bit 0 prepends a valid SessionOpen of the synthetic stream
// (server/service/testing/synthetic_stream.h), so the fuzzer reaches the data
// path quickly (bit 1: without its initial state); bit 2 gives that open
// estimator overrides: the first length-prefixed chunk is taken as the
// overrides YAML (session open under the override policy, issue 17); bit 3
// runs the session on a server whose policy allows every key ("*"), so the
// values reach the options' range checks; bit 4 uses a server with small
// limits (max_image_pixels, drop_oldest slow-reader policy).
//
// Build and run: tools/scripts/fuzz_service.sh. With NV_FUZZ_WRITE_SEEDS=<dir>
// set, LLVMFuzzerInitialize writes a seed corpus of valid streams there.
#include <google/protobuf/io/coded_stream.h>
#include <google/protobuf/io/zero_copy_stream_impl_lite.h>
#include <spdlog/spdlog.h>

#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <memory>
#include <string>

#include "server/service/session.h"
#include "server/service/testing/synthetic_stream.h"

namespace {

namespace pb = ::nerfvins::v1;
using nerfvins::service::ReadAction;
using nerfvins::service::Session;
using nerfvins::service::SessionTransport;

class SinkTransport : public SessionTransport {
 public:
  explicit SinkTransport(Session* s) : s_(s) {}
  void OnOutgoing() override {
    pb::ServerMessage m;
    while (s_->PopOutgoing(&m)) {
    }
  }
  void OnResumeReading() override {}
  void OnFinish(const nerfvins::Status&, bool) override {}

 private:
  Session* s_;
};

std::shared_ptr<const nerfvins::service::ServerResources> Resources(uint8_t flags) {
  auto make = [](bool allow_all, bool small) {
    nerfvins::service::ServerOptions o;
    o.plugins.host.use_env_path = false;
    o.plugins.host.use_default_dir = false;
    if (allow_all) o.client_overrides.allowed_keys = {"*"};
    if (small) {
      o.limits.max_image_pixels = 64 * 48;
      o.limits.slow_reader = "drop_oldest";
    }
    return *nerfvins::service::PrepareServerResources(o);
  };
  static const std::shared_ptr<const nerfvins::service::ServerResources> res[4] = {
      make(false, false), make(true, false), make(false, true), make(true, true)};
  return res[((flags >> 3) & 1) | (((flags >> 4) & 1) << 1)];
}

const nerfvins::service::testing::SyntheticStream& Stream() {
  static const nerfvins::service::testing::SyntheticStream s = [] {
    nerfvins::service::testing::SyntheticStreamOptions o;
    o.width = 64;
    o.height = 48;
    o.duration_s = 0.5;
    return nerfvins::service::testing::MakeSyntheticStream(o);
  }();
  return s;
}

void Append(std::string* out, const pb::ClientMessage& m) {
  std::string bytes = m.SerializeAsString();
  google::protobuf::io::StringOutputStream sos(out);
  google::protobuf::io::CodedOutputStream cos(&sos);
  cos.WriteVarint32(static_cast<uint32_t>(bytes.size()));
  cos.WriteString(bytes);
}

void WriteSeeds(const std::string& dir) {
  const auto& s = Stream();
  int n = 0;
  // Opens with overrides (flags 0x05: default policy; 0x0d: every key allowed).
  for (const char* yaml :
       {"tracker: {num_features: 50}", "tracker: {grid_cols: 65536, grid_rows: 65536}",
        "slam: {max_features: 2147483647}", "msckf: {triangulation: {max_iterations: 7}}",
        "propagator: {max_imu_extrapolation_s: 1e300}", "a: &a [1, 2]\nb: [*a, *a]"}) {
    for (char flags : {'\x05', '\x0d', '\x1d'}) {
      std::string seed(1, flags);
      google::protobuf::io::StringOutputStream sos(&seed);
      {
        google::protobuf::io::CodedOutputStream cos(&sos);
        cos.WriteVarint32(static_cast<uint32_t>(std::strlen(yaml)));
        cos.WriteString(yaml);
      }
      auto msgs = nerfvins::service::testing::MakeDataMessages(s, 8, pb::Frame::PNG);
      for (size_t i = 0; i < msgs.size() && i < 6; ++i) Append(&seed, msgs[i]);
      std::ofstream(dir + "/seed_" + std::to_string(n++), std::ios::binary) << seed;
    }
  }
  for (pb::Frame::Encoding enc :
       {pb::Frame::MONO8, pb::Frame::RGB8, pb::Frame::PNG, pb::Frame::JPEG}) {
    std::string seed(1, '\x01');  // prepend the valid open
    auto msgs = nerfvins::service::testing::MakeDataMessages(s, 8, enc);
    for (size_t i = 0; i < msgs.size() && i < 12; ++i) Append(&seed, msgs[i]);
    pb::ClientMessage end;
    end.mutable_end()->set_reason("seed");
    Append(&seed, end);
    std::ofstream(dir + "/seed_" + std::to_string(n++), std::ios::binary) << seed;
  }
  std::string raw(1, '\x00');
  pb::ClientMessage open;
  *open.mutable_open() = nerfvins::service::testing::MakeOpen(s);
  Append(&raw, open);
  std::ofstream(dir + "/seed_" + std::to_string(n++), std::ios::binary) << raw;
}

}  // namespace

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  spdlog::set_level(spdlog::level::off);  // sessions log every open / end
  if (const char* dir = std::getenv("NV_FUZZ_WRITE_SEEDS")) WriteSeeds(dir);
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size == 0) return 0;
  const uint8_t flags = data[0];
  const auto resources = Resources(flags);
  nerfvins::service::SessionLimits limits =
      nerfvins::service::SessionLimitsFrom(resources->options);
  limits.frame_queue = 2;
  limits.imu_queue = 64;
  limits.response_queue = 8;
  limits.slow_reader_timeout_s = 0.001;  // the sink reads everything; never wait long
  Session session("fuzz", resources, limits, /*threaded=*/false);
  auto transport = std::make_shared<SinkTransport>(&session);
  session.Attach(transport);
  google::protobuf::io::CodedInputStream in(data + 1, static_cast<int>(size - 1));
  if (flags & 1) {
    pb::ClientMessage open;
    *open.mutable_open() = nerfvins::service::testing::MakeOpen(Stream(), (flags & 2) == 0);
    if (flags & 4) {
      uint32_t len = 0;
      std::string yaml;
      if (in.ReadVarint32(&len) && len <= (1u << 16) && in.ReadString(&yaml, static_cast<int>(len)))
        open.mutable_open()->set_estimator_overrides_yaml(yaml);
    }
    session.OnMessage(std::move(open));
    session.RunPendingWork();
  }
  int messages = 0;
  while (!session.ended() && messages < 256) {
    uint32_t len = 0;
    if (!in.ReadVarint32(&len) || len > (1u << 20)) break;
    std::string bytes;
    if (!in.ReadString(&bytes, static_cast<int>(len))) break;
    pb::ClientMessage m;
    if (!m.ParseFromString(bytes)) continue;  // not a message: the transport would have refused it
    ++messages;
    ReadAction a = session.OnMessage(std::move(m));
    session.RunPendingWork();
    if (a == ReadAction::kStop) break;
  }
  session.OnInputEnded();
  session.RunPendingWork();
  session.Detach();
  return 0;
}
