#include "tools/paper_eval/paper_eval.h"

#include <sys/utsname.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iomanip>
#include <map>
#include <mutex>
#include <nlohmann/json.hpp>
#include <optional>
#include <set>
#include <sstream>
#include <thread>

#include "server/estimator/localizer.h"
#include "server/plugin_host/plugin_host.h"
#include "server/sensor/io.h"
#include "tools/eval/eval.h"
#include "tools/eval/plot.h"
#include "tools/map/run_map.h"
#include "tools/paper_eval/reloc_baseline.h"
#include "tools/run/run.h"
#include "tools/sim/sim.h"

#ifndef NERFVINS_PAPER_EVAL_SOURCE_DIR
#define NERFVINS_PAPER_EVAL_SOURCE_DIR ""
#endif

namespace nerfvins::bench {
namespace fs = std::filesystem;
using nlohmann::json;

const char* EvalModeName(EvalMode mode) {
  switch (mode) {
    case EvalMode::kFull:
      return "full";
    case EvalMode::kQuick:
      return "quick";
    case EvalMode::kSmoke:
      return "smoke";
  }
  return "?";
}

namespace {

const std::vector<std::string> kAllDescriptors = {"orb", "akaze", "brisk", "kaze", "sift", "xfeat"};
constexpr double kFailDeg = 5.0;  // the paper's failure marks: ATE over 5 deg
constexpr double kFailCm = 10.0;  // or over 10 cm
constexpr const char* kEnvSequence = "ar_table_02";

}  // namespace

Status PaperEvalOptions::Validate() const {
  if (out_dir.empty()) return InvalidArgumentError("paper_eval: --out is required");
  for (const std::string& d : descriptors) {
    if (std::find(kAllDescriptors.begin(), kAllDescriptors.end(), d) == kAllDescriptors.end()) {
      return InvalidArgumentError("paper_eval: --descriptors: unknown descriptor '" + d +
                                  "' (orb, akaze, brisk, kaze, sift, xfeat)");
    }
  }
  if (train_nerf && mode != EvalMode::kFull) {
    return InvalidArgumentError(
        "paper_eval: --train-nerf is only for the full mode (training is not part of --quick / "
        "--smoke)");
  }
  if (jobs < 1 || jobs > 64) {
    return InvalidArgumentError("paper_eval: --jobs must be in [1, 64], got " +
                                std::to_string(jobs));
  }
  if (report_only && force)
    return InvalidArgumentError("paper_eval: --report-only and --force exclude each other");
  if (train_nerf && !nerf_map_dir.empty()) {
    return InvalidArgumentError("paper_eval: give either --nerf-map or --train-nerf, not both");
  }
  return Status::Ok();
}

EvalPlan MakePlan(const PaperEvalOptions& o) {
  EvalPlan p;
  p.descriptors = kAllDescriptors;
  switch (o.mode) {
    case EvalMode::kFull:
      p.sequences = {"ar_table_02", "ar_table_03", "ar_table_04"};
      p.table1_sequences = p.sequences;
      p.rpe_segments_m = {1, 2, 4, 8, 16};
      break;
    case EvalMode::kQuick:
      // 20 s segments; Table I (six descriptors, KAZE and XFeat take ~0.5 s a
      // job on 2 cores) on the first sequence only.
      p.start_s = 10;
      p.duration_s = 20;
      p.map_start_s = 10;
      p.sequences = {"ar_table_02", "ar_table_03", "ar_table_04"};
      p.table1_sequences = {"ar_table_02"};
      p.rpe_segments_m = {1, 2, 4, 8};
      break;
    case EvalMode::kSmoke:
      p.start_s = 10;
      p.duration_s = 3;
      // The mapping crop whose views overlap ar_table_02 [10, 13] s (so the
      // keyframe and relocalization baselines have keyframes to use).
      p.map_start_s = 30;
      p.sequences = {"ar_table_02"};
      p.table1_sequences = {"ar_table_02"};
      p.descriptors = {"orb", "akaze"};
      p.rpe_segments_m = {0.5, 1};
      p.keyframe_target = 40;
      break;
  }
  if (!o.descriptors.empty()) p.descriptors = o.descriptors;
  return p;
}

namespace {

// ---------------------------------------------------------------------------
// Small helpers
// ---------------------------------------------------------------------------

std::string ReadLoadAvg() {
  std::ifstream f("/proc/loadavg");
  std::string a, b, c;
  if (!(f >> a >> b >> c)) return "unknown";
  return a + " " + b + " " + c;
}

struct MachineInfo {
  std::string arch = "unknown", cpu = "unknown", kernel = "unknown";
  unsigned cores = 0;
};

MachineInfo GetMachine() {
  MachineInfo m;
  struct utsname u;
  if (uname(&u) == 0) {
    m.arch = u.machine;
    m.kernel = std::string(u.sysname) + " " + u.release;
  }
  std::ifstream f("/proc/cpuinfo");
  std::string line;
  while (std::getline(f, line)) {
    const auto colon = line.find(':');
    if (colon == std::string::npos) continue;
    std::string key = line.substr(0, colon);
    key.erase(key.find_last_not_of(" \t") + 1);
    if (key == "model name" || key == "Model" || key == "Hardware") {
      std::string v = line.substr(colon + 1);
      v.erase(0, v.find_first_not_of(" \t"));
      if (!v.empty()) {
        m.cpu = v;
        if (key == "model name") break;
      }
    }
  }
  m.cores = std::thread::hardware_concurrency();
  return m;
}

std::string Shell(const std::string& cmd) {
  std::string out;
  FILE* p = popen(cmd.c_str(), "r");
  if (!p) return out;
  char buf[256];
  while (fgets(buf, sizeof buf, p)) out += buf;
  pclose(p);
  while (!out.empty() && (out.back() == '\n' || out.back() == ' ')) out.pop_back();
  return out;
}

std::string GitCommit(const std::string& source_dir, bool* dirty) {
  *dirty = false;
  if (source_dir.empty() || !fs::exists(fs::path(source_dir) / ".git")) return "unknown";
  const std::string q = "'" + source_dir + "'";
  std::string head = Shell("git -C " + q + " rev-parse HEAD 2>/dev/null");
  if (head.size() != 40) return "unknown";
  *dirty = !Shell("git -C " + q + " status --porcelain --untracked-files=no 2>/dev/null").empty();
  return head;
}

Status WriteText(const fs::path& path, const std::string& text) {
  std::ofstream f(path);
  if (!f) return InvalidArgumentError(path.string() + ": cannot open for writing");
  f << text;
  if (!f) return DataLossError(path.string() + ": write failed");
  return Status::Ok();
}

Result<json> ReadJson(const fs::path& path) {
  std::ifstream f(path);
  if (!f) return NotFoundError(path.string() + ": cannot open");
  try {
    return json::parse(f);
  } catch (const std::exception& e) {
    return DataLossError(path.string() + ": not valid JSON: " + e.what());
  }
}

std::string Fixed(double v, int digits) {
  if (!std::isfinite(v)) return "n/a";
  std::ostringstream os;
  os << std::fixed << std::setprecision(digits) << v;
  return os.str();
}

std::string UtcNow() {
  const std::time_t t = std::time(nullptr);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%d %H:%M:%S UTC", std::gmtime(&t));
  return buf;
}

std::string Signed(double v) { return (v > 0 ? "+" : "") + Fixed(v, 1); }

std::string Clock(double seconds) {
  const int s = static_cast<int>(seconds);
  char buf[32];
  std::snprintf(buf, sizeof buf, "%02d:%02d:%02d", s / 3600, (s / 60) % 60, s % 60);
  return buf;
}

double JsonNum(const json& j, std::initializer_list<const char*> path, double fallback = NAN) {
  const json* cur = &j;
  for (const char* k : path) {
    if (!cur->is_object() || !cur->contains(k)) return fallback;
    cur = &(*cur)[k];
  }
  return cur->is_number() ? cur->get<double>() : fallback;
}

/// The map settings a preset resolves to (after its base: chain), in words.
std::string DescribeMapPreset(const std::string& path) {
  Result<estimator::LocalizerOptions> o = estimator::LoadLocalizerOptions(path);
  if (!o.ok()) return "preset " + path + " unreadable: " + o.status().ToString();
  const estimator::MapPipelineOptions& m = o->map;
  std::ostringstream os;
  os << "render at " << Fixed(m.worker.render_scale, 3) << " of the live resolution, upsampler "
     << m.worker.upsampler << ", descriptor " << m.descriptor << ", a map update every "
     << (m.every_n_frames == 1 ? std::string("frame")
                               : std::to_string(m.every_n_frames) + " frames")
     << ", mode " << estimator::MapUpdateModeName(m.update.mode) << ", baseline "
     << Fixed(m.worker.baseline_m, 2) << " m, "
     << (m.synchronous ? "synchronous" : "worker thread");
  return os.str();
}

// ---------------------------------------------------------------------------
// The plan's datasets, methods and runs
// ---------------------------------------------------------------------------

struct Dataset {
  std::string name;      ///< folder under sim/
  std::string sequence;  ///< trajectory name
  std::string scene;     ///< default | whiteboard | table_moved
};

struct Method {
  std::string key;
  std::string label;
};

struct RunSpec {
  std::string method;
  std::string dataset;
  std::string preset;   ///< estimator preset file
  std::string map_dir;  ///< "" = VIO only
};

struct RunRecord {
  bool have = false;
  std::string error;  ///< why there is no result
  json timing;
  json meta;  ///< runs/<method>/<dataset>.meta.json (jobs, load averages)
  std::optional<eval::EvalReport> none, posyaw;
};

struct RelocRecord {
  bool have = false;
  std::string error;
  json summary;
  std::optional<eval::EvalReport> report;  ///< successful frames, align none
  std::vector<double> all_err_cm;          ///< per evaluated frame, +inf when failed
};

class PaperEval {
 public:
  PaperEval(PaperEvalOptions options, std::ostream& log)
      : o_(std::move(options)), plan_(MakePlan(o_)), log_(log), out_(o_.out_dir) {}

  Result<PaperEvalSummary> Run();

 private:
  Status Preflight();
  Status WritePresets();
  void BuildSteps();
  void RunSteps();
  Status Report();

  std::string DatasetDir(const std::string& name) const { return (out_ / "sim" / name).string(); }
  fs::path RunBase(const RunSpec& r) const { return out_ / "runs" / r.method / r.dataset; }
  std::string MapDir(const std::string& name) const { return (out_ / "maps" / name).string(); }
  std::string NerfMap() const {
    if (!o_.nerf_map_dir.empty()) return o_.nerf_map_dir;
    if (o_.train_nerf) return MapDir("nerf");
    return "";
  }
  bool HaveNerf() const { return !NerfMap().empty(); }

  /// Hash of the preset file and the shipped presets it builds on, so a run
  /// whose configuration changed is not taken as done.
  std::string PresetFingerprint(const std::string& preset) const {
    std::string all;
    for (const std::string& f : {preset, source_ + "/config/estimator/ar_table_map.yaml",
                                 source_ + "/config/estimator/ar_table.yaml"}) {
      std::ifstream in(f);
      std::stringstream ss;
      ss << in.rdbuf();
      all += f + "\n" + ss.str() + "\n";
    }
    std::ostringstream os;
    os << std::hex << std::hash<std::string>{}(all);
    return os.str();
  }
  bool RunDone(const RunSpec& r) const {
    Result<json> m = ReadJson(RunBase(r).string() + ".meta.json");
    return m.ok() && m->value("preset_fingerprint", "") == PresetFingerprint(r.preset);
  }

  Status StepSim(const Dataset& d);
  Status StepMap(const std::string& name, const std::string& renderer, int target);
  Status StepRun(const RunSpec& r);
  Status StepReloc(const std::string& dataset);

  RunRecord LoadRun(const RunSpec& r);
  RelocRecord LoadReloc(const std::string& dataset);
  Result<std::vector<StampedPose>> GroundTruth(const std::string& dataset);

  /// The order in which steps may run: a phase starts when the one before it
  /// has ended (a map needs its simulated dataset, a run its map, the
  /// relocalization baseline the VIO run).
  enum Phase { kPhaseSim = 0, kPhaseMap = 1, kPhaseRun = 2, kPhaseReloc = 3 };
  struct Step {
    std::string name;
    std::function<bool()> done;
    std::function<Status()> run;
    Phase phase = kPhaseSim;
    /// Runs with no other step beside it: its wall time is reported as this
    /// machine's figure, or it is capped by wall time (NeRF training).
    bool exclusive = false;
  };
  /// Runs one step (skip check, progress lines, bookkeeping); thread-safe.
  void RunOneStep(size_t index);

  PaperEvalOptions o_;
  EvalPlan plan_;
  std::ostream& log_;
  fs::path out_;
  std::string shared_, source_;
  std::chrono::steady_clock::time_point t0_ = std::chrono::steady_clock::now();
  std::vector<Dataset> datasets_;
  std::vector<RunSpec> runs_;
  std::vector<Step> steps_;
  std::map<std::string, std::string> step_errors_;  ///< step name -> message
  PaperEvalSummary summary_;
  std::mutex mu_;       ///< guards log_, step_errors_, summary_ and started_ while steps run
  size_t started_ = 0;  ///< steps started so far (the progress counter)
  std::map<std::string, std::string> presets_;  ///< preset key -> path

  double Elapsed() const {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0_).count();
  }
};

// ---------------------------------------------------------------------------
// Preflight: shared data and plugins, with clear errors
// ---------------------------------------------------------------------------

Status PaperEval::Preflight() {
  shared_ = o_.shared_dir.empty() ? sim::FindSharedDir() : o_.shared_dir;
  if (shared_.empty() || !fs::is_directory(shared_)) {
    return NotFoundError("paper_eval: the shared data folder was not found" +
                         (o_.shared_dir.empty()
                              ? std::string(" (set NERFVINS_SHARED_DIR or pass --shared)")
                              : ": '" + o_.shared_dir + "'"));
  }
  shared_ = fs::absolute(shared_).lexically_normal().string();
  source_ = o_.source_dir.empty() ? std::string(NERFVINS_PAPER_EVAL_SOURCE_DIR) : o_.source_dir;
  std::vector<std::string> need;
  std::set<std::string> seqs(plan_.sequences.begin(), plan_.sequences.end());
  seqs.insert(plan_.map_sequence);
  seqs.insert(kEnvSequence);
  for (const std::string& s : seqs) need.push_back(shared_ + "/data/trajectories/" + s + ".txt");
  need.push_back(shared_ + "/" + sim::kDefaultCamCalibRel);
  need.push_back(shared_ + "/" + sim::kDefaultImuCalibRel);
  need.push_back(shared_ + "/models/fsrcnn/FSRCNN_x3.pb");
  if (std::find(plan_.descriptors.begin(), plan_.descriptors.end(), "xfeat") !=
      plan_.descriptors.end()) {
    need.push_back(shared_ + "/models/xfeat/xfeat.onnx");
  }
  need.push_back(source_ + "/config/estimator/ar_table.yaml");
  need.push_back(source_ + "/config/estimator/ar_table_map.yaml");
  for (const std::string& f : need) {
    if (!fs::exists(f)) return NotFoundError("paper_eval: missing input file " + f);
  }
  if (!o_.nerf_map_dir.empty() && !fs::exists(fs::path(o_.nerf_map_dir) / "map.yaml")) {
    return NotFoundError("paper_eval: --nerf-map " + o_.nerf_map_dir + " has no map.yaml");
  }
  PluginHostOptions ho;
  ho.search_dirs = o_.plugin_dirs;
  NV_ASSIGN_OR_RETURN(PluginHost host, PluginHost::Create(ho));
  std::vector<std::string> renderers = {"mesh", "keyframe"};
  if (HaveNerf()) renderers.push_back("nerf");
  for (const std::string& r : renderers) {
    Result<std::string> f = host.Find(PluginKind::kRenderer, r);
    if (!f.ok())
      return f.status().WithContext("paper_eval: renderer plugin '" + r +
                                    "' (build it, or pass --plugin-dir)");
  }
  std::set<std::string> descs(plan_.descriptors.begin(), plan_.descriptors.end());
  descs.insert("orb");
  for (const std::string& d : descs) {
    Result<std::string> f = host.Find(PluginKind::kDescriptor, d);
    if (!f.ok())
      return f.status().WithContext("paper_eval: descriptor plugin '" + d +
                                    "' (build it, or pass --plugin-dir)");
  }
  return Status::Ok();
}

// ---------------------------------------------------------------------------
// Presets: `base: <ar_table_map.yaml>` plus the overrides of each method
// ---------------------------------------------------------------------------

Status PaperEval::WritePresets() {
  const fs::path dir = out_ / "presets";
  fs::create_directories(dir);
  const std::string base =
      fs::absolute(source_ + "/config/estimator/ar_table_map.yaml").lexically_normal().string();
  presets_["vio"] =
      fs::absolute(source_ + "/config/estimator/ar_table.yaml").lexically_normal().string();
  auto write = [&](const std::string& key, const std::string& comment,
                   const std::string& map_body) -> Status {
    std::ostringstream y;
    y << "# paper_eval preset: " << comment << "\n";
    y << "base: " << base << "\n";
    y << "map:\n" << map_body;
    const fs::path p = dir / (key + ".yaml");
    NV_RETURN_IF_ERROR(WriteText(p, y.str()));
    presets_[key] = p.string();
    return Status::Ok();
  };
  NV_RETURN_IF_ERROR(write("map_sync", "the shipped map preset, map updates inline (deterministic)",
                           "  synchronous: true\n"));
  NV_RETURN_IF_ERROR(write("map_async",
                           "the shipped map preset, map updates on the worker thread (real time)",
                           "  synchronous: false\n"));
  NV_RETURN_IF_ERROR(write("map_depth",
                           "the 2D-3D constraint from the rendered depth (beyond the paper)",
                           "  mode: bearing_depth\n  synchronous: true\n"));
  for (const std::string& d : plan_.descriptors) {
    std::ostringstream m;
    m << "  render_scale: 0.3333333333333333\n"
      << "  upsampler: fsrcnn\n"
      << "  fsrcnn_model: " << shared_ << "/models/fsrcnn/FSRCNN_x3.pb\n"
      << "  descriptor: " << d << "\n"
      << (plan_.table1_every_n > 0
              ? "  every_n_frames: " + std::to_string(plan_.table1_every_n) + "\n"
              : "")
      << "  synchronous: true\n";
    if (d == "xfeat")
      m << "  descriptor_config:\n    model: " << shared_ << "/models/xfeat/xfeat.onnx\n";
    NV_RETURN_IF_ERROR(write(
        "table1_" + d, "Table I: " + d + ", rendered at 1/3 and upscaled with FSRCNN x3", m.str()));
  }
  return Status::Ok();
}

// ---------------------------------------------------------------------------
// Steps
// ---------------------------------------------------------------------------

Status PaperEval::StepSim(const Dataset& d) {
  sim::SimOptions so;
  so.trajectory_path = shared_ + "/data/trajectories/" + d.sequence + ".txt";
  so.out_dir = DatasetDir(d.name);
  so.overwrite = true;
  so.start_s = d.name == plan_.map_sequence ? plan_.map_start_s : plan_.start_s;
  so.duration_s = plan_.duration_s;
  NV_ASSIGN_OR_RETURN(so.scene, sim::ParseSceneVariant(d.scene));
  so.seed = o_.seed;
  so.plugin_dirs = o_.plugin_dirs;
  so.progress = false;
  const auto t = std::chrono::steady_clock::now();
  NV_ASSIGN_OR_RETURN(sim::SimSummary s, sim::RunSim(so));
  json m = {
      {"frames", s.num_frames},
      {"imu", s.num_imu},
      {"scene", d.scene},
      {"sequence", d.sequence},
      {"start_s", so.start_s},
      {"duration_s", plan_.duration_s},
      {"seed", o_.seed},
      {"wall_s", std::chrono::duration<double>(std::chrono::steady_clock::now() - t).count()}};
  return WriteText(out_ / "sim" / (d.name + ".done.json"), m.dump(2) + "\n");
}

Status PaperEval::StepMap(const std::string& name, const std::string& renderer, int target) {
  map::MapBuildOptions mo;
  mo.dataset_dir = DatasetDir(plan_.map_sequence);
  mo.renderer = renderer;
  mo.out_dir = MapDir(name);
  mo.poses = "gt";
  mo.target_count = target;
  mo.plugin_dirs = o_.plugin_dirs;
  mo.force = true;
  mo.progress = renderer == "nerf";
  std::ostringstream out, quiet_log;
  // Only the NeRF training (run alone) shows its progress bar on the log; the
  // other maps may build beside another step, and keep their log in a file.
  std::ostream& log = mo.progress ? log_ : quiet_log;
  Result<map::MapBuildSummary> built = map::RunMapBuild(mo, out, log);
  if (!mo.progress) {
    NV_RETURN_IF_ERROR(WriteText(out_ / "maps" / (name + ".log"), quiet_log.str()));
  }
  NV_ASSIGN_OR_RETURN(map::MapBuildSummary s, std::move(built));
  json m = {{"renderer", renderer},
            {"keyframes", s.keyframes},
            {"seconds", s.seconds_total},
            {"dataset", plan_.map_sequence}};
  NV_RETURN_IF_ERROR(WriteText(out_ / "maps" / (name + ".summary.txt"), out.str()));
  return WriteText(out_ / "maps" / (name + ".done.json"), m.dump(2) + "\n");
}

Status PaperEval::StepRun(const RunSpec& r) {
  const fs::path base = RunBase(r);
  fs::create_directories(base.parent_path());
  run::RunOptions ro;
  ro.dataset_dir = DatasetDir(r.dataset);
  ro.config_path = r.preset;
  ro.map_dir = r.map_dir;
  ro.plugin_dirs = o_.plugin_dirs;
  ro.init = run::InitMode::kGroundTruth;
  ro.out_path = base.string() + ".txt";
  ro.timing_json_path = base.string() + ".timing.json";
  ro.progress_every = 0;
  const std::string load_before = ReadLoadAvg();
  std::ofstream runlog(base.string() + ".log");
  Result<run::RunSummary> s = run::RunEstimator(ro, runlog);
  if (!s.ok()) return s.status();
  runlog << s->BriefReport();
  json m = {{"method", r.method},
            {"dataset", r.dataset},
            {"preset", r.preset},
            {"map", r.map_dir},
            {"loadavg_before", load_before},
            {"loadavg_after", ReadLoadAvg()},
            {"wall_s", s->seconds_total},
            {"jobs", o_.jobs},
            {"preset_fingerprint", PresetFingerprint(r.preset)}};
  return WriteText(base.string() + ".meta.json", m.dump(2) + "\n");
}

Status PaperEval::StepReloc(const std::string& dataset) {
  RelocOptions ro;
  ro.dataset_dir = DatasetDir(dataset);
  ro.vio_trajectory_path = RunBase({"vio", dataset, "", ""}).string() + ".txt";
  ro.keyframe_map_dir = MapDir("keyframe");
  ro.render_map_dir = HaveNerf() ? NerfMap() : MapDir("mesh");
  ro.renderer = HaveNerf() ? "nerf" : "mesh";
  ro.plugin_dirs = o_.plugin_dirs;
  ro.every_n = plan_.reloc_every;
  NV_ASSIGN_OR_RETURN(RelocResult res, RunRelocBaseline(ro));
  fs::create_directories(out_ / "reloc");
  NV_RETURN_IF_ERROR(
      WriteTumTrajectory((out_ / "reloc" / (dataset + ".txt")).string(), res.SuccessfulPoses()));
  json frames = json::array();
  for (const RelocFrame& f : res.frames) {
    frames.push_back({{"t_imu_s", f.t_imu_s},
                      {"solved", f.solved},
                      {"success", f.success},
                      {"failure", f.failure},
                      {"keyframe", f.keyframe},
                      {"matches", f.matches},
                      {"inliers", f.inliers},
                      {"err_cm", f.err_cm},
                      {"err_deg", f.err_deg},
                      {"ms", f.ms}});
  }
  json j = {{"renderer", res.renderer},
            {"descriptor", res.descriptor},
            {"every_n", ro.every_n},
            {"k_nearest", ro.k_nearest},
            {"min_inliers", ro.min_inliers},
            {"max_error_cm", ro.max_error_cm},
            {"max_error_deg", ro.max_error_deg},
            {"evaluated", res.evaluated},
            {"solved", res.solved},
            {"succeeded", res.succeeded},
            {"fail_no_solution", res.fail_no_solution},
            {"fail_inliers", res.fail_inliers},
            {"fail_error", res.fail_error},
            {"failure_rate", res.failure_rate},
            {"median_ms", res.median_ms},
            {"frames", frames}};
  return WriteText(out_ / "reloc" / (dataset + ".json"), j.dump(2) + "\n");
}

void PaperEval::BuildSteps() {
  // Datasets.
  datasets_.push_back({plan_.map_sequence, plan_.map_sequence, "default"});
  for (const std::string& s : plan_.sequences) datasets_.push_back({s, s, "default"});
  for (const char* scene : {"whiteboard", "table_moved"}) {
    datasets_.push_back({std::string(kEnvSequence) + "_" + scene, kEnvSequence, scene});
  }
  for (const Dataset& d : datasets_) {
    steps_.push_back({"sim " + d.name + (d.scene == "default" ? "" : " (scene " + d.scene + ")"),
                      [this, d] { return fs::exists(out_ / "sim" / (d.name + ".done.json")); },
                      [this, d] { return StepSim(d); }, kPhaseSim, false});
  }
  // Maps.
  steps_.push_back({"map mesh", [this] { return fs::exists(out_ / "maps" / "mesh.done.json"); },
                    [this] { return StepMap("mesh", "mesh", plan_.keyframe_target); }, kPhaseMap,
                    false});
  steps_.push_back({"map keyframe",
                    [this] { return fs::exists(out_ / "maps" / "keyframe.done.json"); },
                    [this] { return StepMap("keyframe", "keyframe", plan_.keyframe_target); },
                    kPhaseMap, false});
  if (o_.train_nerf) {
    steps_.push_back(
        {"map nerf (training)", [this] { return fs::exists(out_ / "maps" / "nerf.done.json"); },
         [this] { return StepMap("nerf", "nerf", plan_.keyframe_target); }, kPhaseMap, true});
  }
  // Runs.
  const std::string mesh = MapDir("mesh");
  for (const std::string& s : plan_.sequences) runs_.push_back({"vio", s, presets_["vio"], ""});
  for (const std::string& s : plan_.sequences)
    runs_.push_back({"mesh", s, presets_["map_sync"], mesh});
  for (const std::string& s : plan_.sequences)
    runs_.push_back({"keyframe", s, presets_["map_sync"], MapDir("keyframe")});
  for (const std::string& s : plan_.sequences) {
    runs_.push_back({"depth", s, presets_["map_depth"], HaveNerf() ? NerfMap() : mesh});
  }
  if (HaveNerf()) {
    for (const std::string& s : plan_.sequences)
      runs_.push_back({"nerf", s, presets_["map_sync"], NerfMap()});
  }
  for (const std::string& d : plan_.descriptors) {
    for (const std::string& s : plan_.table1_sequences) {
      runs_.push_back({"table1_" + d, s, presets_["table1_" + d], mesh});
    }
  }
  for (const char* scene : {"whiteboard", "table_moved"}) {
    const std::string ds = std::string(kEnvSequence) + "_" + scene;
    runs_.push_back({"vio", ds, presets_["vio"], ""});
    runs_.push_back({"mesh", ds, presets_["map_sync"], mesh});
    if (HaveNerf()) runs_.push_back({"nerf", ds, presets_["map_sync"], NerfMap()});
  }
  runs_.push_back({"async_mesh", plan_.sequences.front(), presets_["map_async"], mesh});
  // Table III quotes the timings of the Table II runs on the localization
  // sequences and of the asynchronous run: those run alone.
  const std::set<std::string> timed_methods = {"vio",   "mesh", "keyframe",
                                               "depth", "nerf", "async_mesh"};
  const std::set<std::string> timed_datasets(plan_.sequences.begin(), plan_.sequences.end());
  for (const RunSpec& r : runs_) {
    const bool timed = timed_methods.count(r.method) > 0 && timed_datasets.count(r.dataset) > 0;
    steps_.push_back({"run " + r.method + " " + r.dataset, [this, r] { return RunDone(r); },
                      [this, r] { return StepRun(r); }, kPhaseRun, timed});
  }
  for (const std::string& s : plan_.sequences) {
    steps_.push_back({"reloc " + s,
                      [this, s] { return fs::exists(out_ / "reloc" / (s + ".json")); },
                      [this, s] { return StepReloc(s); }, kPhaseReloc, false});
  }
}

void PaperEval::RunOneStep(size_t index) {
  Step& st = steps_[index];
  const size_t n = steps_.size();
  auto head = [&](size_t k) {
    char buf[64];
    std::snprintf(buf, sizeof buf, "[%2zu/%zu] %s ", k, n, Clock(Elapsed()).c_str());
    return std::string(buf);
  };
  {
    // One critical section from the counter to the line, so the numbers print in order.
    std::lock_guard<std::mutex> lock(mu_);
    const size_t k = ++started_;
    if (o_.report_only) {
      log_ << head(k) << st.name << ": not run (--report-only)\n";
      return;
    }
    if (!o_.force && st.done()) {
      log_ << head(k) << st.name << ": skipped (outputs exist)\n" << std::flush;
      ++summary_.steps_skipped;
      return;
    }
    log_ << head(k) << st.name << (st.exclusive ? " (alone)" : "") << " ...\n" << std::flush;
  }
  const double t = Elapsed();
  const Status s = st.run();
  std::lock_guard<std::mutex> lock(mu_);
  // With jobs > 1 the lines of several steps interleave: the end line names its step.
  const std::string who = o_.jobs > 1 ? "        " + st.name + ": " : "        ";
  if (s.ok()) {
    ++summary_.steps_run;
    log_ << who << "done in " << Fixed(Elapsed() - t, 1) << " s (load " << ReadLoadAvg() << ")\n"
         << std::flush;
  } else {
    ++summary_.steps_failed;
    step_errors_[st.name] = s.ToString();
    summary_.failures.push_back(st.name + ": " + s.ToString());
    log_ << who << "FAILED after " << Fixed(Elapsed() - t, 1) << " s: " << s.ToString() << "\n"
         << std::flush;
  }
}

void PaperEval::RunSteps() {
  for (Phase phase : {kPhaseSim, kPhaseMap, kPhaseRun, kPhaseReloc}) {
    std::vector<size_t> shared, alone;
    for (size_t i = 0; i < steps_.size(); ++i) {
      if (steps_[i].phase != phase) continue;
      (steps_[i].exclusive ? alone : shared).push_back(i);
    }
    // The steps that run alone first (the Table II runs are the ones a reader
    // looks for in a run cut short), then the shared steps, `jobs` at a time
    // (each step touches only its own outputs; the run, map and sim libraries
    // keep no global state beyond cv::setNumThreads, which every run sets to
    // the same value).
    for (size_t i : alone) RunOneStep(i);
    std::atomic<size_t> next{0};
    auto worker = [&] {
      for (size_t j = next++; j < shared.size(); j = next++) RunOneStep(shared[j]);
    };
    const size_t workers = std::min<size_t>(static_cast<size_t>(o_.jobs), shared.size());
    std::vector<std::thread> pool;
    for (size_t w = 1; w < workers; ++w) pool.emplace_back(worker);
    worker();
    for (std::thread& th : pool) th.join();
  }
}

// ---------------------------------------------------------------------------
// Loading results back from disk
// ---------------------------------------------------------------------------

Result<std::vector<StampedPose>> PaperEval::GroundTruth(const std::string& dataset) {
  return ReadTrajectoryAnyFormat(DatasetDir(dataset) +
                                 "/mav0/state_groundtruth_estimate0/data.csv");
}

RunRecord PaperEval::LoadRun(const RunSpec& r) {
  RunRecord rec;
  const std::string step = "run " + r.method + " " + r.dataset;
  auto err = step_errors_.find(step);
  const fs::path base = RunBase(r);
  if (!fs::exists(base.string() + ".meta.json")) {
    rec.error = err != step_errors_.end() ? "failed: " + err->second : "not run";
    return rec;
  }
  Result<json> t = ReadJson(base.string() + ".timing.json");
  if (!t.ok()) {
    rec.error = t.status().ToString();
    return rec;
  }
  rec.timing = *t;
  if (Result<json> m = ReadJson(base.string() + ".meta.json"); m.ok()) rec.meta = *m;
  Result<std::vector<StampedPose>> est = ReadTumTrajectory(base.string() + ".txt");
  Result<std::vector<StampedPose>> gt = GroundTruth(r.dataset);
  if (!est.ok() || !gt.ok()) {
    rec.error = !est.ok() ? est.status().ToString() : gt.status().ToString();
    return rec;
  }
  eval::EvalOptions eo;
  eo.rpe_segments_m = plan_.rpe_segments_m;
  eo.name = r.method + " " + r.dataset;
  for (eval::AlignMode mode : {eval::AlignMode::kNone, eval::AlignMode::kPosYaw}) {
    if (mode == eval::AlignMode::kPosYaw && r.method != "vio") continue;
    eo.align = mode;
    Result<eval::EvalReport> rep = eval::EvaluateTrajectories(*est, *gt, eo);
    if (!rep.ok()) {
      rec.error = rep.status().ToString();
      return rec;
    }
    const std::string suffix = std::string(".eval_") + eval::AlignModeName(mode) + ".json";
    Status w = eval::WriteJson(base.string() + suffix, *rep);
    if (!w.ok()) log_ << "warning: " << w.ToString() << "\n";
    (mode == eval::AlignMode::kNone ? rec.none : rec.posyaw) = *rep;
  }
  rec.have = true;
  return rec;
}

RelocRecord PaperEval::LoadReloc(const std::string& dataset) {
  RelocRecord rec;
  const fs::path p = out_ / "reloc" / (dataset + ".json");
  if (!fs::exists(p)) {
    auto err = step_errors_.find("reloc " + dataset);
    rec.error = err != step_errors_.end() ? "failed: " + err->second : "not run";
    return rec;
  }
  Result<json> j = ReadJson(p);
  if (!j.ok()) {
    rec.error = j.status().ToString();
    return rec;
  }
  rec.summary = *j;
  for (const json& f : (*j)["frames"]) {
    rec.all_err_cm.push_back(f["success"].get<bool>() ? f["err_cm"].get<double>()
                                                      : std::numeric_limits<double>::infinity());
  }
  rec.summary.erase("frames");
  Result<std::vector<StampedPose>> est =
      ReadTumTrajectory((out_ / "reloc" / (dataset + ".txt")).string());
  Result<std::vector<StampedPose>> gt = GroundTruth(dataset);
  if (est.ok() && gt.ok() && est->size() >= 3) {
    eval::EvalOptions eo;
    eo.align = eval::AlignMode::kNone;
    eo.rpe_segments_m = plan_.rpe_segments_m;
    eo.max_dt_s = 0.01;
    eo.name = "reloc " + dataset;
    Result<eval::EvalReport> rep = eval::EvaluateTrajectories(*est, *gt, eo);
    if (rep.ok()) rec.report = *rep;
  }
  rec.have = true;
  return rec;
}

// ---------------------------------------------------------------------------
// Tables
// ---------------------------------------------------------------------------

std::string AteCell(const eval::EvalReport& r, bool mark_failures = true) {
  const double deg = r.ate_rot_deg.rmse, cm = r.ate_trans_cm.rmse;
  std::string cell = Fixed(deg, 3) + " / " + Fixed(cm, 2);
  if (mark_failures &&
      (deg > kFailDeg || cm > kFailCm || !std::isfinite(deg) || !std::isfinite(cm))) {
    cell = "✗ (" + cell + ")";
  }
  return cell;
}

std::string AverageCell(const std::vector<const eval::EvalReport*>& reps, size_t expected) {
  if (reps.empty() || reps.size() != expected) return "n/a";
  double deg = 0, cm = 0;
  for (const auto* r : reps) {
    deg += r->ate_rot_deg.rmse;
    cm += r->ate_trans_cm.rmse;
  }
  deg /= reps.size();
  cm /= reps.size();
  std::string cell = Fixed(deg, 3) + " / " + Fixed(cm, 2);
  if (deg > kFailDeg || cm > kFailCm) cell = "✗ (" + cell + ")";
  return cell;
}

json StripEval(const eval::EvalReport& r) {
  json j = eval::ToJson(r);
  j.erase("per_pose");
  for (json& seg : j["rpe"]) seg.erase("samples");
  return j;
}

/// Stage statistics out of a timing JSON: {"mean", "median"} of a key path.
struct Stage {
  double mean = NAN, median = NAN;
  double weight = 0;
};

Stage StageOf(const json& timing, const std::string& table, const std::string& key) {
  Stage s;
  const json* t = nullptr;
  if (table == "map") {
    if (timing.contains("map") && timing["map"].contains("stages_ms"))
      t = &timing["map"]["stages_ms"];
  } else if (timing.contains("stages_ms") && timing["stages_ms"].contains(table)) {
    t = &timing["stages_ms"][table];
  }
  if (!t || !t->contains(key)) return s;
  s.mean = (*t)[key].value("mean", NAN);
  s.median = (*t)[key].value("median", NAN);
  s.weight = timing.value("num_images", 0);
  return s;
}

/// Weighted mean of the per-run means, median of the per-run medians.
Stage Pool(const std::vector<Stage>& v) {
  Stage out;
  double w = 0, m = 0;
  std::vector<double> med;
  for (const Stage& s : v) {
    if (!std::isfinite(s.mean)) continue;
    const double wi = std::max(1.0, s.weight);
    m += wi * s.mean;
    w += wi;
    med.push_back(s.median);
  }
  if (w == 0) return out;
  out.mean = m / w;
  std::sort(med.begin(), med.end());
  const size_t n = med.size();
  out.median = n % 2 ? med[n / 2] : 0.5 * (med[n / 2 - 1] + med[n / 2]);
  out.weight = w;
  return out;
}

Stage Sum(const Stage& a, const Stage& b) {
  Stage s;
  if (!std::isfinite(a.mean)) return b;
  if (!std::isfinite(b.mean)) return a;
  s.mean = a.mean + b.mean;
  s.median = a.median + b.median;  // an upper-bound style figure, labelled as a sum
  s.weight = a.weight;
  return s;
}

std::string StageCell(const Stage& s) {
  if (!std::isfinite(s.mean)) return "-";
  return Fixed(s.mean, 2) + " (" + Fixed(s.median, 2) + ")";
}

Status PaperEval::Report() {
  const MachineInfo machine = GetMachine();
  bool dirty = false;
  const std::string commit = GitCommit(source_, &dirty);
  const std::string loadavg = ReadLoadAvg();
  fs::create_directories(out_ / "figures");

  std::map<std::pair<std::string, std::string>, RunRecord> rec;
  for (const RunSpec& r : runs_) rec[{r.method, r.dataset}] = LoadRun(r);
  std::map<std::string, RelocRecord> reloc;
  for (const std::string& s : plan_.sequences) reloc[s] = LoadReloc(s);
  auto get = [&](const std::string& m, const std::string& d) -> const RunRecord* {
    auto it = rec.find({m, d});
    return it == rec.end() ? nullptr : &it->second;
  };

  json results;
  results["commit"] = commit;
  results["commit_dirty"] = dirty;
  results["mode"] = EvalModeName(o_.mode);
  results["machine"] = {{"arch", machine.arch},
                        {"cpu", machine.cpu},
                        {"cores", machine.cores},
                        {"kernel", machine.kernel},
                        {"loadavg_at_report", loadavg}};
  results["plan"] = {{"start_s", plan_.start_s},
                     {"duration_s", plan_.duration_s},
                     {"map_sequence", plan_.map_sequence},
                     {"map_start_s", plan_.map_start_s},
                     {"sequences", plan_.sequences},
                     {"table1_sequences", plan_.table1_sequences},
                     {"table1_every_n", plan_.table1_every_n},
                     {"descriptors", plan_.descriptors},
                     {"rpe_segments_m", plan_.rpe_segments_m},
                     {"keyframe_target", plan_.keyframe_target},
                     {"reloc_every", plan_.reloc_every},
                     {"nerf_map", NerfMap()},
                     {"seed", o_.seed}};
  for (const auto& [key, r] : rec) {
    json& j = results["runs"][key.first][key.second];
    if (!r.have) {
      j["error"] = r.error;
      continue;
    }
    j["timing"] = r.timing;
    if (r.none) j["eval_none"] = StripEval(*r.none);
    if (r.posyaw) j["eval_posyaw"] = StripEval(*r.posyaw);
  }
  for (const auto& [s, r] : reloc) {
    json& j = results["reloc"][s];
    if (!r.have) {
      j["error"] = r.error;
      continue;
    }
    j = r.summary;
    if (r.report) j["eval_none"] = StripEval(*r.report);
  }

  const std::string span =
      plan_.duration_s > 0
          ? Fixed(plan_.duration_s, 0) + " s segments starting at " + Fixed(plan_.start_s, 0) + " s"
          : "whole sequences";
  auto seq_header = [&](const std::vector<std::string>& seqs, std::ostringstream& t,
                        const std::string& first, const std::string& last) {
    t << "| " << first << " |";
    for (const std::string& s : seqs) t << " " << s << " |";
    t << " " << last << " |\n|---|";
    for (size_t i = 0; i <= seqs.size(); ++i) t << "---|";
    t << "\n";
  };
  auto cell_of = [&](const RunRecord* r) -> std::string {
    if (!r) return "not run";
    if (!r->have) return r->error.rfind("failed", 0) == 0 ? "failed" : r->error;
    return AteCell(*r->none);
  };

  // ---- Table I -------------------------------------------------------------
  std::ostringstream t1;
  t1 << "### Table I: descriptors (map rendered at 1/3 resolution, upscaled with FSRCNN x3; "
        "renderer_mesh map)\n\n"
     << "ATE as rotation deg / position cm (RMSE, align none), " << span << "; "
     << (plan_.descriptors.empty()
             ? std::string("no descriptor")
             : DescribeMapPreset(presets_["table1_" + plan_.descriptors.front()]))
     << " (presets/table1_*.yaml). ✗ marks a failure as in the paper (ATE over 5 deg or 10 cm). "
     << "ms per extraction = the median describe time of a map update (live + rendered image) / 2; "
     << "matches and inliers per applied update, averaged over the sequences.";
  {
    // Table I runs may share the machine with other steps (--jobs): say so.
    int jobs_max = 0;
    for (const std::string& d : plan_.descriptors) {
      for (const std::string& sq : plan_.table1_sequences) {
        const RunRecord* r = get("table1_" + d, sq);
        if (r && r->have) jobs_max = std::max(jobs_max, r->meta.value("jobs", 1));
      }
    }
    if (jobs_max > 1) {
      t1 << " These runs ran up to " << jobs_max << " steps at once on the " << machine.cores
         << " cores (--jobs), so their ms are those of a loaded machine (see Table III for timings "
            "run alone).";
    }
    t1 << "\n\n";
  }
  {
    t1 << "| Descriptor | ms / extraction | matches / update | inliers / update |";
    for (const std::string& s : plan_.table1_sequences) t1 << " " << s << " |";
    t1 << " Average |\n|---|---|---|---|";
    for (size_t i = 0; i <= plan_.table1_sequences.size(); ++i) t1 << "---|";
    t1 << "\n";
    for (const std::string& d : plan_.descriptors) {
      std::vector<double> ms, matches, inliers;
      std::vector<const eval::EvalReport*> reps;
      std::string cells;
      for (const std::string& s : plan_.table1_sequences) {
        const RunRecord* r = get("table1_" + d, s);
        cells += " " + cell_of(r) + " |";
        if (r && r->have) {
          ms.push_back(JsonNum(r->timing, {"map", "stages_ms", "describe", "median"}) / 2.0);
          matches.push_back(JsonNum(r->timing, {"map", "matches_per_update"}));
          inliers.push_back(JsonNum(r->timing, {"map", "inliers_per_update"}));
          reps.push_back(&*r->none);
        }
      }
      auto mean = [](const std::vector<double>& v) {
        if (v.empty()) return std::numeric_limits<double>::quiet_NaN();
        double s = 0;
        for (double x : v) s += x;
        return s / v.size();
      };
      t1 << "| " << d << " | " << Fixed(mean(ms), 1) << " | " << Fixed(mean(matches), 1) << " | "
         << Fixed(mean(inliers), 1) << " |" << cells << " "
         << AverageCell(reps, plan_.table1_sequences.size()) << " |\n";
      results["table1"][d] = {{"ms_per_extraction", mean(ms)},
                              {"matches_per_update", mean(matches)},
                              {"inliers_per_update", mean(inliers)}};
    }
  }

  // ---- Table II ------------------------------------------------------------
  std::ostringstream t2;
  const std::string depth_map =
      HaveNerf() ? "renderer_nerf" : "renderer_mesh (no --nerf-map given)";
  const std::string map_span =
      plan_.duration_s > 0
          ? ", " + Fixed(plan_.duration_s, 0) + " s from " + Fixed(plan_.map_start_s, 0) + " s"
          : "";
  t2 << "### Table II: ATE per sequence (rotation deg / position cm, RMSE)\n\n"
     << "Map from the simulated " << plan_.map_sequence << " (default scene, 424x240" << map_span
     << ", ground-truth keyframe poses, " << plan_.keyframe_target << " keyframes wanted), "
     << "localization with --init gt on " << span
     << ", evaluated with align none (the map frame is the "
     << "simulator's world); VIO only also with posyaw. Map updates (the shipped ar_table_map "
        "preset, "
     << "presets/map_sync.yaml): " << DescribeMapPreset(presets_["map_sync"])
     << ". ✗: ATE over 5 deg or 10 cm.\n\n";
  seq_header(plan_.sequences, t2, "Method", "Average");
  auto table2_row = [&](const std::string& label, const std::string& method, bool posyaw) {
    t2 << "| " << label << " |";
    std::vector<const eval::EvalReport*> reps;
    for (const std::string& s : plan_.sequences) {
      const RunRecord* r = get(method, s);
      if (r && r->have && (posyaw ? r->posyaw.has_value() : r->none.has_value())) {
        const eval::EvalReport& e = posyaw ? *r->posyaw : *r->none;
        t2 << " " << AteCell(e) << " |";
        reps.push_back(&e);
      } else {
        t2 << " " << cell_of(r) << " |";
      }
    }
    t2 << " " << AverageCell(reps, plan_.sequences.size()) << " |\n";
  };
  table2_row("VIO only (align none)", "vio", false);
  table2_row("VIO only (align posyaw)", "vio", true);
  if (HaveNerf()) {
    table2_row("NeRF-VINS, renderer_nerf", "nerf", false);
  } else {
    t2 << "| NeRF-VINS, renderer_nerf |";
    for (size_t i = 0; i <= plan_.sequences.size(); ++i) t2 << " not run: no --nerf-map |";
    t2 << "\n";
  }
  table2_row("NeRF-VINS, renderer_mesh (oracle)", "mesh", false);
  table2_row("Keyframe baseline (renderer_keyframe)", "keyframe", false);
  table2_row("Depth-aided NeRF-VINS (bearing_depth, " + depth_map + ")", "depth", false);
  {
    t2 << "| Single-shot relocalization (PnP on " << plan_.reloc_every << "th frames) |";
    std::vector<const eval::EvalReport*> reps;
    int evaluated = 0, succeeded = 0;
    for (const std::string& s : plan_.sequences) {
      const RelocRecord& r = reloc[s];
      if (!r.have) {
        t2 << " " << (r.error.rfind("failed", 0) == 0 ? "failed" : r.error) << " |";
        continue;
      }
      evaluated += r.summary.value("evaluated", 0);
      succeeded += r.summary.value("succeeded", 0);
      const double fr = 100.0 * r.summary.value("failure_rate", 1.0);
      if (r.report) {
        t2 << " " << AteCell(*r.report, false) << ", fail " << Fixed(fr, 0) << " % |";
        reps.push_back(&*r.report);
      } else {
        t2 << " no success, fail " << Fixed(fr, 0) << " % |";
      }
    }
    const double fr = evaluated > 0 ? 100.0 * (evaluated - succeeded) / evaluated : NAN;
    std::string avg =
        reps.size() == plan_.sequences.size() ? AverageCell(reps, reps.size()) : "n/a";
    t2 << " " << avg << ", fail " << Fixed(fr, 0) << " % |\n";
    results["table2"]["reloc_failure_rate_percent"] = fr;
  }
  t2 << "\nSingle-shot relocalization: for every " << plan_.reloc_every
     << "th frame, the 3 keyframes of the "
     << "keyframe map nearest to the VIO estimate, RGB + depth rendered at their poses with "
     << (HaveNerf() ? "renderer_nerf" : "renderer_mesh") << ", ORB matches, the rendered keypoints "
     << "back-projected with the depth, cv::solvePnPRansac, the best of the three kept. ATE over "
        "the "
     << "successful frames; a frame fails with no solution, < 15 inliers, or an error over 10 cm / "
        "5 deg "
     << "(then it is not in the ATE).\n";
  // Issue 4 acceptance figures.
  {
    std::vector<double> mesh_cm, mesh_deg, ratio;
    bool all = true;
    for (const std::string& s : plan_.sequences) {
      const RunRecord* m = get("mesh", s);
      const RunRecord* v = get("vio", s);
      if (!(m && m->have && v && v->have)) {
        all = false;
        continue;
      }
      mesh_cm.push_back(m->none->ate_trans_cm.rmse);
      mesh_deg.push_back(m->none->ate_rot_deg.rmse);
      ratio.push_back(m->none->ate_trans_cm.rmse / v->none->ate_trans_cm.rmse);
    }
    if (all && !mesh_cm.empty()) {
      double cm = 0, deg = 0, worst = 0;
      for (size_t i = 0; i < mesh_cm.size(); ++i) {
        cm += mesh_cm[i] / mesh_cm.size();
        deg += mesh_deg[i] / mesh_deg.size();
        worst = std::max(worst, ratio[i]);
      }
      t2 << "\nIssue 4 check (mesh oracle): average ATE " << Fixed(cm, 2) << " cm / "
         << Fixed(deg, 3)
         << " deg (target <= 1.0 cm, <= 0.3 deg): " << (cm <= 1.0 && deg <= 0.3 ? "met" : "NOT met")
         << "; worst ratio to VIO-only (align none) " << Fixed(worst, 3)
         << " (target <= 1/3): " << (worst <= 1.0 / 3.0 ? "met" : "NOT met") << ".\n";
      results["issue4"]["mesh_avg_cm"] = cm;
      results["issue4"]["mesh_avg_deg"] = deg;
      results["issue4"]["mesh_worst_ratio_to_vio"] = worst;
    }
    // RPE growth: the largest segment with samples vs the first one, pooled.
    std::vector<double> first, last;
    double last_len = 0;
    for (const std::string& s : plan_.sequences) {
      const RunRecord* m = get("mesh", s);
      if (!(m && m->have) || m->none->rpe.empty()) continue;
      const auto& rpe = m->none->rpe;
      first.insert(first.end(), rpe.front().trans_err_cm.begin(), rpe.front().trans_err_cm.end());
      for (auto it = rpe.rbegin(); it != rpe.rend(); ++it) {
        if (!it->trans_err_cm.empty() && it->length_m > rpe.front().length_m) {
          if (it->length_m >= last_len) {
            if (it->length_m > last_len) last.clear();
            last_len = it->length_m;
            last.insert(last.end(), it->trans_err_cm.begin(), it->trans_err_cm.end());
          }
          break;
        }
      }
    }
    if (!first.empty() && !last.empty()) {
      const eval::ErrorStats a = eval::ComputeErrorStats(first), b = eval::ComputeErrorStats(last);
      t2 << "Bounded error (mesh oracle): RPE at " << Fixed(last_len, 1) << " m "
         << Fixed(b.rmse, 2) << " cm vs at " << Fixed(plan_.rpe_segments_m.front(), 1) << " m "
         << Fixed(a.rmse, 2) << " cm (ratio " << Fixed(b.rmse / a.rmse, 2)
         << ", issue 4 target at 8 m vs 1 m: <= 1.5).\n";
      results["issue4"]["rpe_ratio"] = b.rmse / a.rmse;
      results["issue4"]["rpe_ratio_lengths_m"] = {plan_.rpe_segments_m.front(), last_len};
    }
  }

  // ---- Table III -----------------------------------------------------------
  std::ostringstream t3;
  t3 << "### Table III: time per step, mean (median) ms per image, wall clock\n\n"
     << "Machine: " << machine.arch << ", " << machine.cpu << ", " << machine.cores
     << " cores (std::thread::hardware_concurrency), " << machine.kernel
     << ". Load average at the report: " << loadavg
     << " (the machine is shared: see the per-run load averages in runs/*/*.meta.json). "
     << "Pooled over the localization sequences (means weighted by images, medians = median of the "
     << "per-sequence medians). Map steps are per map update job (synchronous runs: on the VIO "
        "thread; "
     << "async: on the worker thread). Update = the MSCKF/SLAM update + the map update in the "
        "filter. "
     << "Total (VIO thread) = the estimator thread's time per image including the map updates it "
     << "applied.\n\n";
  struct Col {
    std::string label, method;
    std::vector<std::string> datasets;
  };
  std::vector<Col> cols = {{"VIO only", "vio", plan_.sequences}};
  if (HaveNerf()) cols.push_back({"NeRF-VINS nerf", "nerf", plan_.sequences});
  cols.push_back({"NeRF-VINS mesh", "mesh", plan_.sequences});
  cols.push_back({"Keyframe", "keyframe", plan_.sequences});
  cols.push_back({"Depth-aided", "depth", plan_.sequences});
  cols.push_back({"NeRF-VINS mesh, async (" + plan_.sequences.front() + ")",
                  "async_mesh",
                  {plan_.sequences.front()}});
  t3 << "| Step |";
  for (const Col& c : cols) t3 << " " << c.label << " |";
  t3 << "\n|---|";
  for (size_t i = 0; i < cols.size(); ++i) t3 << "---|";
  t3 << "\n";
  auto pooled = [&](const Col& c, const std::string& table, const std::string& key) {
    std::vector<Stage> v;
    for (const std::string& d : c.datasets) {
      const RunRecord* r = get(c.method, d);
      if (r && r->have) v.push_back(StageOf(r->timing, table, key));
    }
    return Pool(v);
  };
  struct Row {
    std::string label;
    std::function<Stage(const Col&)> f;
    std::string json_key;
  };
  std::vector<Row> rows = {
      {"Tracking", [&](const Col& c) { return pooled(c, "wall", "tracking"); }, "tracking"},
      {"Rendering", [&](const Col& c) { return pooled(c, "map", "render"); }, "rendering"},
      {"Upsampling", [&](const Col& c) { return pooled(c, "map", "upsample"); }, "upsampling"},
      {"Descriptor extraction (2 images)",
       [&](const Col& c) { return pooled(c, "map", "describe"); }, "describe"},
      {"Local matching (+ geometric check)",
       [&](const Col& c) { return pooled(c, "map", "match"); }, "match"},
      {"Update (filter; sum of the two medians)",
       [&](const Col& c) {
         return Sum(pooled(c, "wall", "update"), pooled(c, "map", "map_update"));
       },
       "update"},
      {"Total (VIO thread)", [&](const Col& c) { return pooled(c, "wall", "vio_thread"); },
       "total_vio_thread"},
      {"Total (VIO thread, CPU time)", [&](const Col& c) { return pooled(c, "cpu", "vio_thread"); },
       "total_vio_thread_cpu"},
      {"Map job (render to match)", [&](const Col& c) { return pooled(c, "map", "job"); },
       "map_job"},
  };
  for (const Row& row : rows) {
    t3 << "| " << row.label << " |";
    for (const Col& c : cols) {
      const Stage s = row.f(c);
      t3 << " " << StageCell(s) << " |";
      results["table3"][c.method][row.json_key] = {
          {"mean_ms", std::isfinite(s.mean) ? json(s.mean) : json(nullptr)},
          {"median_ms", std::isfinite(s.median) ? json(s.median) : json(nullptr)}};
    }
    t3 << "\n";
  }
  {
    const RunRecord* a = get("async_mesh", plan_.sequences.front());
    const RunRecord* v = get("vio", plan_.sequences.front());
    if (a && a->have && v && v->have) {
      const double ma = JsonNum(a->timing, {"stages_ms", "wall", "vio_thread", "median"});
      const double mv = JsonNum(v->timing, {"stages_ms", "wall", "vio_thread", "median"});
      const double ca = JsonNum(a->timing, {"stages_ms", "cpu", "vio_thread", "median"});
      const double cv = JsonNum(v->timing, {"stages_ms", "cpu", "vio_thread", "median"});
      t3 << "\nReal time (" << plan_.sequences.front()
         << ", mesh + orb, worker thread): median VIO-thread ms " << Fixed(ma, 2) << " vs VIO only "
         << Fixed(mv, 2) << " (" << Signed(100.0 * (ma / mv - 1.0)) << " %; CPU time "
         << Fixed(ca, 2) << " vs " << Fixed(cv, 2) << ", " << Signed(100.0 * (ca / cv - 1.0))
         << " %; issue 4 target: within 10 %). Map updates applied at "
         << Fixed(JsonNum(a->timing, {"map", "rate_hz"}), 2) << " Hz (submitted "
         << Fixed(JsonNum(a->timing, {"map", "submitted"}), 0) << ", applied "
         << Fixed(JsonNum(a->timing, {"map", "applied"}), 0) << ", dropped "
         << Fixed(JsonNum(a->timing, {"map", "dropped"}), 0) << ", stale "
         << Fixed(JsonNum(a->timing, {"map", "stale"}), 0) << "); its ATE " << AteCell(*a->none)
         << " deg / cm.\n";
      results["realtime"] = {{"vio_thread_median_ms_map_async", ma},
                             {"vio_thread_median_ms_vio", mv},
                             {"vio_thread_median_cpu_ms_map_async", ca},
                             {"vio_thread_median_cpu_ms_vio", cv},
                             {"map_rate_hz", JsonNum(a->timing, {"map", "rate_hz"})}};
    }
  }

  // ---- Table IV ------------------------------------------------------------
  std::ostringstream t4;
  t4 << "### Table IV: environment change (map from the default scene; " << kEnvSequence
     << " simulated with another scene)\n\nATE rotation deg / position cm (RMSE, align none), "
     << span
     << ". The default column repeats Table II. The last row gives the share of frames whose image "
        "differs "
     << "from the default scene's (a change the camera never sees cannot affect the result).\n\n"
     << "| Method | default | whiteboard | table_moved |\n|---|---|---|---|\n";
  std::vector<std::pair<std::string, std::string>> env_methods = {{"VIO only", "vio"}};
  if (HaveNerf()) env_methods.push_back({"NeRF-VINS, renderer_nerf", "nerf"});
  env_methods.push_back({"NeRF-VINS, renderer_mesh (oracle)", "mesh"});
  for (const auto& [label, m] : env_methods) {
    t4 << "| " << label << " | " << cell_of(get(m, kEnvSequence)) << " |";
    for (const char* scene : {"whiteboard", "table_moved"}) {
      const RunRecord* r = get(m, std::string(kEnvSequence) + "_" + scene);
      t4 << " " << cell_of(r) << " |";
    }
    t4 << "\n";
  }
  if (!HaveNerf())
    t4 << "| NeRF-VINS, renderer_nerf | not run: no --nerf-map | not run: no --nerf-map | not run: "
          "no --nerf-map |\n";
  // How much of the segment sees the change: frames whose image differs from
  // the default-scene frame of the same stamp (every 5th frame compared).
  t4 << "| Frames showing the change | - |";
  for (const char* scene : {"whiteboard", "table_moved"}) {
    const fs::path a = fs::path(DatasetDir(kEnvSequence)) / "mav0" / "cam0" / "data";
    const fs::path b =
        fs::path(DatasetDir(std::string(kEnvSequence) + "_" + scene)) / "mav0" / "cam0" / "data";
    int compared = 0, differ = 0, k = 0;
    std::error_code ec;
    if (fs::is_directory(a, ec) && fs::is_directory(b, ec)) {
      std::vector<fs::path> files;
      for (const auto& e : fs::directory_iterator(a, ec)) files.push_back(e.path().filename());
      std::sort(files.begin(), files.end());
      for (const fs::path& f : files) {
        if (k++ % 5 != 0 || !fs::exists(b / f)) continue;
        std::ifstream fa(a / f, std::ios::binary), fb(b / f, std::ios::binary);
        const std::string da((std::istreambuf_iterator<char>(fa)),
                             std::istreambuf_iterator<char>());
        const std::string db((std::istreambuf_iterator<char>(fb)),
                             std::istreambuf_iterator<char>());
        ++compared;
        if (da != db) ++differ;
      }
    }
    const double pct = compared > 0 ? 100.0 * differ / compared : NAN;
    t4 << " " << Fixed(pct, 0) << " % (" << differ << " of " << compared << ") |";
    results["table4"][scene]["percent_frames_changed"] = pct;
  }
  t4 << "\n";
  t4 << "\nIssue 4 target: the mesh-oracle ATE <= 2.0 cm on each changed scene.\n";

  // ---- Figures ---------------------------------------------------------------
  // Recall curves: collected first, then drawn on thresholds from 0 to a
  // round value above the 95th percentile of the finite errors (<= 20 cm).
  std::vector<std::pair<std::string, std::vector<double>>> recall_errs;
  auto thresholds_for = [](const std::vector<std::pair<std::string, std::vector<double>>>& sets) {
    std::vector<double> all;
    for (const auto& [label, e] : sets) {
      for (double x : e) {
        if (std::isfinite(x)) all.push_back(x);
      }
    }
    double top = 20.0;
    if (!all.empty()) {
      std::sort(all.begin(), all.end());
      const double p95 = all[std::min(all.size() - 1, static_cast<size_t>(0.95 * all.size()))];
      top = 1.0;
      for (double c : {1.0, 2.0, 5.0, 10.0, 20.0}) {
        top = c;
        if (c >= 1.5 * p95) break;
      }
    }
    std::vector<double> t;
    for (int i = 0; i <= 100; ++i) t.push_back(top * i / 100.0);
    return t;
  };
  std::vector<eval::BoxplotSeries> box_t, box_r;
  std::vector<std::string> groups;
  for (double L : plan_.rpe_segments_m) groups.push_back(Fixed(L, L < 1 ? 1 : 0) + " m");
  auto add_method = [&](const std::string& label, const std::string& method,
                        const std::vector<std::string>& seqs) {
    std::vector<double> errs;
    eval::BoxplotSeries bt{label, std::vector<std::vector<double>>(groups.size())};
    eval::BoxplotSeries br{label, std::vector<std::vector<double>>(groups.size())};
    for (const std::string& s : seqs) {
      const RunRecord* r = get(method, s);
      if (!(r && r->have)) continue;
      errs.insert(errs.end(), r->none->trans_err_cm.begin(), r->none->trans_err_cm.end());
      for (size_t g = 0; g < groups.size() && g < r->none->rpe.size(); ++g) {
        const auto& seg = r->none->rpe[g];
        bt.samples[g].insert(bt.samples[g].end(), seg.trans_err_cm.begin(), seg.trans_err_cm.end());
        br.samples[g].insert(br.samples[g].end(), seg.rot_err_deg.begin(), seg.rot_err_deg.end());
      }
    }
    if (errs.empty()) return;
    recall_errs.push_back({label, errs});
    box_t.push_back(bt);
    box_r.push_back(br);
  };
  add_method("VIO only", "vio", plan_.sequences);
  if (HaveNerf()) add_method("NeRF-VINS nerf", "nerf", plan_.sequences);
  add_method("NeRF-VINS mesh", "mesh", plan_.sequences);
  add_method("Keyframe", "keyframe", plan_.sequences);
  add_method("Depth-aided", "depth", plan_.sequences);
  {
    std::vector<double> errs;
    eval::BoxplotSeries bt{"Single-shot PnP", std::vector<std::vector<double>>(groups.size())};
    eval::BoxplotSeries br{"Single-shot PnP", std::vector<std::vector<double>>(groups.size())};
    for (const std::string& s : plan_.sequences) {
      const RelocRecord& r = reloc[s];
      errs.insert(errs.end(), r.all_err_cm.begin(), r.all_err_cm.end());
      if (!r.report) continue;
      for (size_t g = 0; g < groups.size() && g < r.report->rpe.size(); ++g) {
        const auto& seg = r.report->rpe[g];
        bt.samples[g].insert(bt.samples[g].end(), seg.trans_err_cm.begin(), seg.trans_err_cm.end());
        br.samples[g].insert(br.samples[g].end(), seg.rot_err_deg.begin(), seg.rot_err_deg.end());
      }
    }
    if (!errs.empty()) {
      recall_errs.push_back({"Single-shot PnP (failures never recalled)", errs});
      box_t.push_back(bt);
      box_r.push_back(br);
    }
  }
  std::vector<eval::RecallCurve> curves;
  {
    const std::vector<double> thresholds = thresholds_for(recall_errs);
    for (const auto& [label, e] : recall_errs)
      curves.push_back({label, thresholds, eval::RecallPercent(e, thresholds)});
  }
  std::vector<std::string> figures;
  auto note = [&](const Status& s, const std::string& name) {
    if (s.ok()) {
      figures.push_back(name);
    } else {
      log_ << "warning: figure " << name << ": " << s.ToString() << "\n";
    }
  };
  if (!curves.empty()) {
    eval::PlotOptions po;
    po.title = "Recall: % of poses within a position error (align none, " +
               std::string(EvalModeName(o_.mode)) + ")";
    note(eval::WriteRecallPlot((out_ / "figures" / "recall.png").string(), curves, po),
         "figures/recall.png");
    po.title = "RPE translation per segment length (align none)";
    po.y_label = "translation error [cm]";
    note(eval::WriteBoxplot((out_ / "figures" / "rpe_trans.png").string(), groups, box_t, po),
         "figures/rpe_trans.png");
    po.title = "RPE rotation per segment length (align none)";
    po.y_label = "rotation error [deg]";
    note(eval::WriteBoxplot((out_ / "figures" / "rpe_rot.png").string(), groups, box_r, po),
         "figures/rpe_rot.png");
  }
  {
    std::vector<std::pair<std::string, std::vector<double>>> e1;
    for (const std::string& d : plan_.descriptors) {
      std::vector<double> errs;
      for (const std::string& s : plan_.table1_sequences) {
        const RunRecord* r = get("table1_" + d, s);
        if (r && r->have)
          errs.insert(errs.end(), r->none->trans_err_cm.begin(), r->none->trans_err_cm.end());
      }
      if (!errs.empty()) e1.push_back({d, errs});
    }
    std::vector<eval::RecallCurve> c1;
    const std::vector<double> thresholds = thresholds_for(e1);
    for (const auto& [label, e] : e1)
      c1.push_back({label, thresholds, eval::RecallPercent(e, thresholds)});
    if (!c1.empty()) {
      eval::PlotOptions po;
      po.title = "Table I descriptors: recall (1/3 render + FSRCNN, mesh map)";
      note(eval::WriteRecallPlot((out_ / "figures" / "recall_table1.png").string(), c1, po),
           "figures/recall_table1.png");
    }
  }
  for (const char* m : {"vio", "mesh", "nerf"}) {
    const RunRecord* r = get(m, plan_.sequences.front());
    if (!(r && r->have)) continue;
    const std::string name =
        std::string("figures/trajectory_") + m + "_" + plan_.sequences.front() + ".png";
    note(eval::WriteTrajectoryPlot((out_ / name).string(), *r->none), name);
  }

  // ---- Files -----------------------------------------------------------------
  NV_RETURN_IF_ERROR(WriteText(out_ / "table1.md", t1.str()));
  NV_RETURN_IF_ERROR(WriteText(out_ / "table2.md", t2.str()));
  NV_RETURN_IF_ERROR(WriteText(out_ / "table3.md", t3.str()));
  NV_RETURN_IF_ERROR(WriteText(out_ / "table4.md", t4.str()));
  results["figures"] = figures;
  if (Result<json> calls = ReadJson(out_ / "calls.json"); calls.ok()) results["calls"] = *calls;
  results["failures"] = summary_.failures;
  results["seconds_this_call"] = Elapsed();
  {
    std::ofstream f(out_ / "results.json");
    if (!f)
      return InvalidArgumentError((out_ / "results.json").string() + ": cannot open for writing");
    f << results.dump(2, ' ', false, json::error_handler_t::replace) << "\n";
  }
  std::ostringstream rd;
  rd << "# paper_eval results (" << EvalModeName(o_.mode) << ")\n\n"
     << "- commit: `" << commit << "`"
     << (dirty ? " (with uncommitted changes in the working tree)" : "") << "\n"
     << "- machine: " << machine.arch << ", " << machine.cpu << ", " << machine.cores << " cores, "
     << machine.kernel << "; load average at the report " << loadavg << "\n"
     << "- protocol: map from the simulated " << plan_.map_sequence << ", localization on";
  for (const std::string& s : plan_.sequences) rd << " " << s;
  rd << " (" << span << "), --init gt, align none; simulator seed " << o_.seed << "\n"
     << "- report written " << UtcNow() << " by commit `" << commit << "`\n";
  if (Result<json> calls = ReadJson(out_ / "calls.json"); calls.ok() && calls->is_array()) {
    rd << "- the step outputs come from these calls (calls.json):\n";
    for (const json& c : *calls) {
      rd << "  - " << c.value("started_utc", "?") << ", " << c.value("mode", "?") << ", commit `"
         << c.value("commit", "?") << "`" << (c.value("commit_dirty", false) ? " (dirty)" : "")
         << ": " << c.value("steps_run", 0) << " steps run, " << c.value("steps_skipped", 0)
         << " skipped, " << c.value("steps_failed", 0) << " failed in "
         << Fixed(c.value("seconds", 0.0), 0) << " s, load average "
         << c.value("loadavg_start", "?") << " at the start, " << c.value("loadavg_end", "?")
         << " at the end\n";
    }
  }
  if (!NerfMap().empty()) rd << "- NeRF map: " << NerfMap() << "\n";
  if (!summary_.failures.empty()) {
    rd << "\n## Failed steps\n\n";
    for (const std::string& f : summary_.failures) rd << "- " << f << "\n";
  }
  rd << "\n"
     << t1.str() << "\n"
     << t2.str() << "\n"
     << t3.str() << "\n"
     << t4.str() << "\n## Figures\n\n";
  for (const std::string& f : figures) rd << "- [" << f << "](" << f << ")\n";
  rd << "\nAll numbers: results.json. Per run: "
        "runs/<method>/<dataset>.{txt,timing.json,eval_none.json,log}; "
     << "presets in presets/.\n";
  NV_RETURN_IF_ERROR(WriteText(out_ / "README.md", rd.str()));
  log_ << "tables: " << (out_ / "table1.md").string() << " .. table4.md, "
       << (out_ / "README.md").string() << "\n";
  return Status::Ok();
}

Result<PaperEvalSummary> PaperEval::Run() {
  NV_RETURN_IF_ERROR(o_.Validate());
  NV_RETURN_IF_ERROR(Preflight());
  std::error_code ec;
  fs::create_directories(out_ / "sim", ec);
  fs::create_directories(out_ / "maps", ec);
  if (ec)
    return InvalidArgumentError(o_.out_dir + ": cannot create the output folder: " + ec.message());
  const MachineInfo m = GetMachine();
  log_ << "paper_eval (" << EvalModeName(o_.mode) << ") -> " << fs::absolute(out_).string() << "\n"
       << "shared data " << shared_ << ", machine " << m.arch << " / " << m.cpu << " / " << m.cores
       << " cores, load " << ReadLoadAvg() << "\n";
  NV_RETURN_IF_ERROR(WritePresets());
  BuildSteps();
  const std::string started = UtcNow(), load_start = ReadLoadAvg();
  RunSteps();
  if (!o_.report_only) {
    // The calls that produced the step outputs (a resumed evaluation has several).
    bool dirty = false;
    const std::string commit = GitCommit(source_, &dirty);
    json calls = json::array();
    if (Result<json> old = ReadJson(out_ / "calls.json"); old.ok() && old->is_array()) calls = *old;
    calls.push_back({{"started_utc", started},
                     {"commit", commit},
                     {"commit_dirty", dirty},
                     {"mode", EvalModeName(o_.mode)},
                     {"jobs", o_.jobs},
                     {"steps_run", summary_.steps_run},
                     {"steps_skipped", summary_.steps_skipped},
                     {"steps_failed", summary_.steps_failed},
                     {"seconds", Elapsed()},
                     {"loadavg_start", load_start},
                     {"loadavg_end", ReadLoadAvg()}});
    NV_RETURN_IF_ERROR(WriteText(out_ / "calls.json", calls.dump(2) + "\n"));
  }
  log_ << "[report] " << Clock(Elapsed()) << " tables and figures\n";
  NV_RETURN_IF_ERROR(Report());
  summary_.seconds = Elapsed();
  return summary_;
}

}  // namespace

Result<PaperEvalSummary> RunPaperEval(const PaperEvalOptions& options, std::ostream& log) {
  PaperEval e(options, log);
  return e.Run();
}

}  // namespace nerfvins::bench
