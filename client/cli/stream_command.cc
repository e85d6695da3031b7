#include "client/cli/stream_command.h"

#include <cstdlib>
#include <fstream>
#include <iostream>
#include <memory>
#include <sstream>

#include "client/cli/stream.h"

namespace nerfvins::client {

namespace {

struct StreamArgs {
  StreamOptions options;
  std::string init = "gt";
  std::string encoding = "png";
  bool realtime = false;
  bool fast = false;
  bool quiet = false;
  std::string tls_roots_file;
  std::string token_file;
};

int Run(StreamArgs& a) {
  StreamOptions& o = a.options;
  if (a.realtime && a.fast) {
    std::cerr << "nerfvins-client stream: --realtime and --fast exclude each other\n";
    return 2;
  }
  o.realtime = a.realtime;
  if (a.init == "gt") {
    o.init = InitMode::kGroundTruth;
  } else if (a.init == "static") {
    o.init = InitMode::kStatic;
  } else {
    std::cerr << "nerfvins-client stream: --init must be gt or static, got '" << a.init << "'\n";
    return 2;
  }
  if (a.encoding == "png") {
    o.encoding = FrameEncoding::kPng;
  } else if (a.encoding == "jpeg") {
    o.encoding = FrameEncoding::kJpeg;
  } else if (a.encoding == "raw") {
    o.encoding = FrameEncoding::kMono8;  // MONO8 or RGB8 by the image
  } else {
    std::cerr << "nerfvins-client stream: --encoding must be jpeg, png or raw, got '" << a.encoding
              << "'\n";
    return 2;
  }
  if (!a.tls_roots_file.empty()) {
    std::ifstream in(a.tls_roots_file);
    if (!in) {
      std::cerr << "nerfvins-client stream: cannot read --tls-roots " << a.tls_roots_file << "\n";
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
      std::cerr << "nerfvins-client stream: " << token.status().message() << "\n";
      return 2;
    }
    for (const std::string& w : warnings)
      std::cerr << "nerfvins-client stream: WARNING: " << w << "\n";
    o.connect.token = *token;
  }
  if (a.quiet) o.status_period_s = 0;
  Result<StreamSummary> r = RunStream(o, std::cerr);
  if (!r.ok()) {
    std::cerr << "nerfvins-client stream: " << r.status().ToString() << "\n";
    return 1;
  }
  return 0;
}

}  // namespace

void AddStreamCommand(CLI::App& app, int* exit_code) {
  auto args = std::make_shared<StreamArgs>();
  StreamOptions& o = args->options;
  CLI::App* cmd = app.add_subcommand(
      "stream",
      "stream an EuRoC/ASL dataset to a server (IMU ahead of frames) and write the poses as TUM");
  cmd->add_option("--server", o.connect.address, "server address host:port")->required();
  cmd->add_option("--dataset", o.dataset_dir, "ASL dataset folder (holds mav0/)")->required();
  cmd->add_option("--calib", o.camchain_path,
                  "Kalibr camchain YAML (default: <dataset>/kalibr_imucam_chain.yaml)");
  cmd->add_option("--imu-calib", o.imu_calib_path,
                  "Kalibr IMU YAML (default: <dataset>/kalibr_imu_chain.yaml)");
  cmd->add_option("--calib-name", o.calibration_name,
                  "use a calibration configured on the server instead");
  cmd->add_option("--init", args->init,
                  "gt: the ground-truth state (as nerfvins-run --init gt); static: from the IMU")
      ->capture_default_str();
  cmd->add_option("--map", o.map_id, "map id (a map session); default: VIO only");
  cmd->add_option("--map-alignment", o.map_alignment,
                  "T_map_world of a map session with --init static: identity, \"x y z qx qy qz "
                  "qw [s]\", or a file holding that line (required then; with --init gt the "
                  "session starts in the map's world)");
  cmd->add_flag("--realtime", args->realtime, "pace the stream at the sensor rate");
  cmd->add_flag("--fast", args->fast, "send as fast as the server accepts (the default)");
  cmd->add_option("--encoding", args->encoding, "frame encoding: jpeg | png | raw")
      ->capture_default_str();
  cmd->add_option("--jpeg-quality", o.jpeg_quality, "JPEG quality [1, 100]")->capture_default_str();
  cmd->add_flag("--color", o.color,
                "send colour images as they are (default: 8-bit grey, as nerfvins-run reads them)");
  cmd->add_option("--static-imu-lookback", o.static_imu_lookback_s,
                  "--init static: seconds of IMU sent before the first frame (nerfvins-run: 3 x "
                  "initializer.window_s)")
      ->capture_default_str();
  cmd->add_option("--token", o.connect.token,
                  "bearer token (visible in ps; prefer --token-file or $NERFVINS_TOKEN)");
  cmd->add_option("--token-file", args->token_file,
                  "file holding the bearer token (first non-comment line)");
  cmd->add_flag("--tls", o.connect.tls, "use TLS (system roots unless --tls-roots)");
  cmd->add_option("--tls-roots", args->tls_roots_file,
                  "PEM file of the roots to trust (implies --tls)");
  cmd->add_option("--tls-server-name", o.connect.tls_server_name,
                  "name to verify in the server certificate");
  cmd->add_option("--preset", o.preset, "estimator preset on the server (default: the server's)");
  cmd->add_option("--overrides", o.estimator_overrides_yaml,
                  "estimator options YAML merged over the preset");
  cmd->add_flag("--lossless", o.lossless, "ask the server to process every frame (no drops)");
  cmd->add_flag("--predicted", o.predicted_poses, "ask for IMU-rate predicted poses");
  cmd->add_option("--imu-batch", o.imu_batch_size, "IMU samples per message")
      ->capture_default_str();
  cmd->add_option("--max-frames", o.max_frames, "stop after N frames (0 = all)");
  cmd->add_option("--out", o.out_path, "write the trajectory here (TUM + 12 covariance columns)");
  cmd->add_option("--connect-timeout", o.connect.connect_timeout_s,
                  "seconds to wait for the server")
      ->capture_default_str();
  cmd->add_flag("--quiet", args->quiet, "no live status line");
  cmd->callback([args, exit_code] { *exit_code = Run(*args); });
}

}  // namespace nerfvins::client
