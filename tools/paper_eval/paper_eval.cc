#include "tools/paper_eval/paper_eval.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <limits>
#include <map>
#include <mutex>
#include <nlohmann/json.hpp>
#include <optional>
#include <set>
#include <sstream>
#include <thread>

#include "server/plugin_host/plugin_host.h"
#include "server/sensor/io.h"
#include "tools/eval/eval.h"
#include "tools/map/run_map.h"
#include "tools/paper_eval/reloc_baseline.h"
#include "tools/paper_eval/report.h"
#include "tools/paper_eval/util.h"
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

}  // namespace

Status PaperEvalOptions::Validate() const {
  if (out_dir.empty()) return InvalidArgumentError("paper_eval: --out is required");
  if (realism != kRealismD455 && realism != kRealismClean) {
    return InvalidArgumentError("paper_eval: --realism must be d455 or clean, got '" + realism +
                                "'");
  }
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
  p.realism = o.realism;
  p.env_changes = {{"whiteboard", "whiteboard", ""}, {"table_moved", "table_moved", ""}};
  if (o.realism == kRealismD455) {
    p.env_changes.push_back({"evening", "default", "evening"});
    p.env_changes.push_back({"lamp", "default", "lamp"});
  }
  return p;
}

namespace {

/// "hh:mm:ss" of the progress lines.
std::string Clock(double seconds) {
  const int s = static_cast<int>(seconds);
  char buf[32];
  std::snprintf(buf, sizeof buf, "%02d:%02d:%02d", s / 3600, (s / 60) % 60, s % 60);
  return buf;
}

// ---------------------------------------------------------------------------
// The plan's datasets, methods and runs
// ---------------------------------------------------------------------------

struct Dataset {
  std::string name;      ///< folder under sim/
  std::string sequence;  ///< trajectory name
  std::string scene;     ///< default | whiteboard | table_moved
  std::string lighting;  ///< "" = the world's default | evening | lamp
};

struct RunSpec {
  std::string method;
  std::string dataset;
  std::string preset;   ///< estimator preset file
  std::string map_dir;  ///< "" = VIO only
};

class PaperEval {
 public:
  PaperEval(PaperEvalOptions options, std::ostream& log)
      : o_(std::move(options)), plan_(MakePlan(o_)), log_(log), out_(o_.out_dir) {}

  Result<PaperEvalSummary> Run();

 private:
  Status Preflight();
  Status WritePresets();
  /// The steps of the plan, in phase order (a phase's steps in the order they run).
  void BuildSteps();
  void AddSimSteps();    ///< the datasets (map, localization, changed scenes)
  void AddMapSteps();    ///< mesh, keyframe (and nerf with --train-nerf)
  void PlanRuns();       ///< runs_: every estimator run of the tables
  void AddRunSteps();    ///< one step per run; the timed ones run alone
  void AddRelocSteps();  ///< the relocalization baseline per localization sequence
  void RunSteps();
  /// Loads the step outputs back and writes the tables, figures, results.json
  /// and README.md (report.h).
  Status Report();

  std::string DatasetDir(const std::string& name) const {
    return SimDatasetDir(out_, name).string();
  }
  fs::path RunBase(const RunSpec& r) const { return out_ / "runs" / r.method / r.dataset; }
  std::string MapDir(const std::string& name) const { return (out_ / "maps" / name).string(); }
  std::string NerfMap() const {
    if (!o_.nerf_map_dir.empty()) return o_.nerf_map_dir;
    if (o_.train_nerf) return MapDir("nerf");
    return "";
  }
  bool HaveNerf() const { return !NerfMap().empty(); }
  bool D455() const { return o_.realism == kRealismD455; }
  /// The shipped estimator presets of the world (config/estimator/).
  std::string VioPreset() const { return D455() ? "ar_table_d455.yaml" : "ar_table.yaml"; }
  std::string MapPreset() const { return D455() ? "ar_table_map_d455.yaml" : "ar_table_map.yaml"; }
  /// The map of the Table I runs: NeRF renders as in the paper when there is a
  /// NeRF map, else the mesh oracle.
  std::string Table1Map() const { return HaveNerf() ? NerfMap() : MapDir("mesh"); }
  /// OUT/world.json holds the world of the step outputs: refuses to mix two.
  Status CheckWorld();

  /// Hash of the preset file and the shipped presets it builds on, so a run
  /// whose configuration changed is not taken as done.
  std::string PresetFingerprint(const std::string& preset) const {
    std::string all;
    for (const std::string& f :
         {preset, source_ + "/config/estimator/ar_table_map.yaml",
          source_ + "/config/estimator/ar_table.yaml", source_ + "/config/estimator/" + MapPreset(),
          source_ + "/config/estimator/" + VioPreset()}) {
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
  need.push_back(source_ + "/config/estimator/" + VioPreset());
  need.push_back(source_ + "/config/estimator/" + MapPreset());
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
      fs::absolute(source_ + "/config/estimator/" + MapPreset()).lexically_normal().string();
  presets_["vio"] =
      fs::absolute(source_ + "/config/estimator/" + VioPreset()).lexically_normal().string();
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
  // FSRCNN against plain bicubic upscaling, with the main configuration's descriptor (ORB).
  std::ostringstream bicubic;
  bicubic << "  render_scale: 0.3333333333333333\n"
          << "  upsampler: bicubic\n"
          << "  descriptor: orb\n"
          << (plan_.table1_every_n > 0
                  ? "  every_n_frames: " + std::to_string(plan_.table1_every_n) + "\n"
                  : "")
          << "  synchronous: true\n";
  NV_RETURN_IF_ERROR(write(std::string(kTable1Bicubic),
                           "Table I: orb, rendered at 1/3 and upscaled bicubically (no FSRCNN)",
                           bicubic.str()));
  return Status::Ok();
}

// ---------------------------------------------------------------------------
// Steps
// ---------------------------------------------------------------------------

Status PaperEval::CheckWorld() {
  const fs::path p = out_ / "world.json";
  // The world of the outputs already there: world.json, or (outputs of a
  // paper_eval from before the realism existed) the mapping sim's record,
  // whose missing "realism" means clean.
  std::string was;
  if (fs::exists(p)) {
    NV_ASSIGN_OR_RETURN(json w, ReadJson(p));
    was = w.value("realism", "");
  } else if (Result<json> sim = ReadJson(out_ / "sim" / (plan_.map_sequence + ".done.json"));
             sim.ok()) {
    was = sim->value("realism", kRealismClean);
  }
  if (!was.empty() && was != o_.realism && (o_.report_only || !o_.force)) {
    return InvalidArgumentError(
        "paper_eval: " + o_.out_dir + " holds the step outputs of the '" + was +
        "' world, not of --realism " + o_.realism +
        (o_.report_only
             ? " (pass --realism " + was + ")"
             : " (pass --realism " + was + ", use another --out, or --force to redo every step)"));
  }
  if (o_.report_only) return Status::Ok();
  return WriteText(p, json({{"realism", o_.realism}}).dump(2) + "\n");
}

Status PaperEval::StepSim(const Dataset& d) {
  sim::SimOptions so;
  so.trajectory_path = shared_ + "/data/trajectories/" + d.sequence + ".txt";
  so.out_dir = DatasetDir(d.name);
  so.overwrite = true;
  so.start_s = d.name == plan_.map_sequence ? plan_.map_start_s : plan_.start_s;
  so.duration_s = plan_.duration_s;
  NV_ASSIGN_OR_RETURN(so.scene, sim::ParseSceneVariant(d.scene));
  NV_ASSIGN_OR_RETURN(so.realism, sim::RealismPreset(o_.realism));
  // The lighting of nerfvins-sim: day with realism (the mapping run's), flat without.
  const std::string lighting = !d.lighting.empty() ? d.lighting : D455() ? "day" : "flat";
  NV_ASSIGN_OR_RETURN(so.lighting, sim::ParseSceneLighting(lighting));
  so.seed = o_.seed;
  so.plugin_dirs = o_.plugin_dirs;
  so.progress = false;
  const auto t = std::chrono::steady_clock::now();
  NV_ASSIGN_OR_RETURN(sim::SimSummary s, sim::RunSim(so));
  json m = {
      {"frames", s.num_frames},
      {"imu", s.num_imu},
      {"scene", d.scene},
      {"realism", o_.realism},
      {"lighting", lighting},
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
  AddSimSteps();
  AddMapSteps();
  PlanRuns();
  AddRunSteps();
  AddRelocSteps();
}

void PaperEval::AddSimSteps() {
  datasets_.push_back({plan_.map_sequence, plan_.map_sequence, "default", ""});
  for (const std::string& s : plan_.sequences) datasets_.push_back({s, s, "default", ""});
  for (const EnvChange& c : plan_.env_changes) {
    datasets_.push_back(
        {std::string(kEnvSequence) + "_" + c.name, kEnvSequence, c.scene, c.lighting});
  }
  for (const Dataset& d : datasets_) {
    const std::string what = (d.scene == "default" ? "" : " (scene " + d.scene + ")") +
                             (d.lighting.empty() ? "" : " (lighting " + d.lighting + ")");
    steps_.push_back({"sim " + d.name + what,
                      [this, d] { return fs::exists(out_ / "sim" / (d.name + ".done.json")); },
                      [this, d] { return StepSim(d); }, kPhaseSim, false});
  }
}

void PaperEval::AddMapSteps() {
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
}

void PaperEval::PlanRuns() {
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
      runs_.push_back({"table1_" + d, s, presets_["table1_" + d], Table1Map()});
    }
  }
  for (const std::string& s : plan_.table1_sequences) {
    runs_.push_back({kTable1Bicubic, s, presets_[kTable1Bicubic], Table1Map()});
  }
  for (const EnvChange& c : plan_.env_changes) {
    const std::string ds = std::string(kEnvSequence) + "_" + c.name;
    runs_.push_back({"vio", ds, presets_["vio"], ""});
    runs_.push_back({"mesh", ds, presets_["map_sync"], mesh});
    if (HaveNerf()) runs_.push_back({"nerf", ds, presets_["map_sync"], NerfMap()});
  }
  runs_.push_back({"async_mesh", plan_.sequences.front(), presets_["map_async"], mesh});
}

void PaperEval::AddRunSteps() {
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
}

void PaperEval::AddRelocSteps() {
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
// The report (report.h): the tables, figures, results.json and README.md
// ---------------------------------------------------------------------------

Status PaperEval::Report() {
  ReportInput in;
  in.out_dir = out_;
  in.source_dir = source_;
  in.mode = o_.mode;
  in.seed = o_.seed;
  in.plan = plan_;
  in.nerf_map = NerfMap();
  in.presets = presets_;
  for (const RunSpec& r : runs_) in.runs[{r.method, r.dataset}] = LoadRun(r);
  for (const std::string& s : plan_.sequences) in.reloc[s] = LoadReloc(s);
  in.failures = summary_.failures;
  in.call_start = t0_;
  return WriteReport(in, log_);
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
  log_ << "paper_eval (" << EvalModeName(o_.mode) << ", world " << o_.realism << ") -> "
       << fs::absolute(out_).string() << "\n"
       << "shared data " << shared_ << ", machine " << m.arch << " / " << m.cpu << " / " << m.cores
       << " cores, load " << ReadLoadAvg() << "\n";
  NV_RETURN_IF_ERROR(CheckWorld());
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
