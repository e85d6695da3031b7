// libFuzzer target: arbitrary bytes as a sequence of serialized ClientMessages
// driven through the session state machine (validation, dispatch, open
// resolution, frame decoding and the estimator) without a network.
//
// Input format: repeated [varint length][ClientMessage bytes]. A first byte
// with the low bit set prepends a valid SessionOpen of the synthetic stream
// (server/service/testing/synthetic_stream.h), so the fuzzer reaches the
// data path quickly; the rest is up to the fuzzer.
//
// Build and run: tools/scripts/fuzz_service.sh. With NV_FUZZ_WRITE_SEEDS=<dir>
// set, LLVMFuzzerInitialize writes a seed corpus of valid streams there.
#include <google/protobuf/io/coded_stream.h>
#include <google/protobuf/io/zero_copy_stream_impl_lite.h>
#include <spdlog/spdlog.h>

#include <cstdint>
#include <cstdlib>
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

std::shared_ptr<const nerfvins::service::ServerResources> Resources() {
  static std::shared_ptr<const nerfvins::service::ServerResources> res = [] {
    nerfvins::service::ServerOptions o;
    o.plugins.host.use_env_path = false;
    o.plugins.host.use_default_dir = false;
    return *nerfvins::service::PrepareServerResources(o);
  }();
  return res;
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
  nerfvins::service::SessionLimits limits;
  limits.frame_queue = 2;
  limits.imu_queue = 64;
  limits.response_queue = 8;
  Session session("fuzz", Resources(), limits, /*threaded=*/false);
  auto transport = std::make_shared<SinkTransport>(&session);
  session.Attach(transport);
  if (data[0] & 1) {
    pb::ClientMessage open;
    *open.mutable_open() = nerfvins::service::testing::MakeOpen(Stream(), (data[0] & 2) == 0);
    session.OnMessage(std::move(open));
    session.RunPendingWork();
  }
  google::protobuf::io::CodedInputStream in(data + 1, static_cast<int>(size - 1));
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
