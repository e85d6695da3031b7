#include "tools/paper_eval/report.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <functional>
#include <iterator>
#include <limits>
#include <sstream>

#include "server/estimator/localizer.h"
#include "tools/eval/plot.h"
#include "tools/paper_eval/util.h"

namespace nerfvins::bench {
namespace fs = std::filesystem;
using nlohmann::json;

namespace {

constexpr double kFailDeg = 5.0;  // the paper's failure marks: ATE over 5 deg
constexpr double kFailCm = 10.0;  // or over 10 cm

// ---------------------------------------------------------------------------
// Cells and numbers
// ---------------------------------------------------------------------------

std::string Signed(double v) { return (v > 0 ? "+" : "") + Fixed(v, 1); }

double JsonNum(const json& j, std::initializer_list<const char*> path, double fallback = NAN) {
  const json* cur = &j;
  for (const char* k : path) {
    if (!cur->is_object() || !cur->contains(k)) return fallback;
    cur = &(*cur)[k];
  }
  return cur->is_number() ? cur->get<double>() : fallback;
}

/// The mean of `v`; NaN when empty.
double MeanOf(const std::vector<double>& v) {
  if (v.empty()) return std::numeric_limits<double>::quiet_NaN();
  double s = 0;
  for (double x : v) s += x;
  return s / v.size();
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

// ---------------------------------------------------------------------------
// Table III: stage statistics out of the timing JSONs
// ---------------------------------------------------------------------------

/// {"mean", "median"} of one stage of a timing JSON, weighted by its images.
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

// ---------------------------------------------------------------------------
// Figures: recall thresholds
// ---------------------------------------------------------------------------

using LabelledErrors = std::vector<std::pair<std::string, std::vector<double>>>;

/// Recall thresholds from 0 to a round value above the 95th percentile of the
/// finite errors (<= 20 cm), 101 of them.
std::vector<double> RecallThresholds(const LabelledErrors& sets) {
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
}

std::vector<eval::RecallCurve> RecallCurves(const LabelledErrors& sets) {
  std::vector<eval::RecallCurve> curves;
  const std::vector<double> thresholds = RecallThresholds(sets);
  for (const auto& [label, e] : sets)
    curves.push_back({label, thresholds, eval::RecallPercent(e, thresholds)});
  return curves;
}

// ---------------------------------------------------------------------------
// The report
// ---------------------------------------------------------------------------

class ReportWriter {
 public:
  ReportWriter(const ReportInput& in, std::ostream& log)
      : in_(in), plan_(in.plan), out_(in.out_dir), log_(log), machine_(GetMachine()) {
    commit_ = GitCommit(in_.source_dir, &dirty_);
    loadavg_ = ReadLoadAvg();
    span_ = plan_.duration_s > 0 ? Fixed(plan_.duration_s, 0) + " s segments starting at " +
                                       Fixed(plan_.start_s, 0) + " s"
                                 : "whole sequences";
  }

  Status Write();

 private:
  // results.json: the commit, the machine, the plan and every run and relocalization.
  void ResultsHeader();
  // The tables (each also adds its numbers to results.json).
  std::string Table1();
  std::string Table2();
  std::string Table2Row(const std::string& label, const std::string& method, bool posyaw) const;
  std::string RelocRow();
  std::string RelocNote() const;
  std::string Issue4Checks();
  std::string Table3();
  std::string RealTimeLine();
  std::string Table4();
  std::string FramesShowingChange();
  // The figures; each adds the file names it wrote to *figures.
  void RecallAndRpeFigures(std::vector<std::string>* figures) const;
  void Table1RecallFigure(std::vector<std::string>* figures) const;
  void TrajectoryFigures(std::vector<std::string>* figures) const;
  void Note(const Status& s, const std::string& name, std::vector<std::string>* figures) const;
  // The files that sum it all up.
  Status WriteResultsJson(const std::vector<std::string>& figures);
  Status WriteReadme(const std::vector<std::string>& tables,
                     const std::vector<std::string>& figures) const;

  bool HaveNerf() const { return !in_.nerf_map.empty(); }
  /// "the d455 world (nerfvins-sim --realism d455, lighting day)" or the clean one.
  std::string World() const {
    return plan_.realism == kRealismClean
               ? "the clean world (nerfvins-sim --realism clean: ideal sensors, flat lighting)"
               : "the " + plan_.realism + " world (nerfvins-sim --realism " + plan_.realism +
                     ": noise, blur, auto-exposure, IMU and calibration errors; lighting day)";
  }
  std::string Preset(const std::string& key) const {
    auto it = in_.presets.find(key);
    return it == in_.presets.end() ? "" : it->second;
  }
  const RunRecord* Get(const std::string& method, const std::string& dataset) const {
    auto it = in_.runs.find({method, dataset});
    return it == in_.runs.end() ? nullptr : &it->second;
  }
  /// A run's Table II/IV cell: its ATE, or why there is none.
  static std::string CellOf(const RunRecord* r) {
    if (!r) return "not run";
    if (!r->have) return r->error.rfind("failed", 0) == 0 ? "failed" : r->error;
    return AteCell(*r->none);
  }
  /// "| first | s1 | s2 | ... | last |" and its separator line.
  static void SeqHeader(const std::vector<std::string>& seqs, std::ostringstream& t,
                        const std::string& first, const std::string& last) {
    t << "| " << first << " |";
    for (const std::string& s : seqs) t << " " << s << " |";
    t << " " << last << " |\n|---|";
    for (size_t i = 0; i <= seqs.size(); ++i) t << "---|";
    t << "\n";
  }

  const ReportInput& in_;
  const EvalPlan& plan_;
  const fs::path out_;
  std::ostream& log_;
  const MachineInfo machine_;
  std::string commit_;
  bool dirty_ = false;
  std::string loadavg_;
  std::string span_;  ///< "3 s segments starting at 10 s" | "whole sequences"
  json results_;
};

Status ReportWriter::Write() {
  fs::create_directories(out_ / "figures");
  ResultsHeader();
  const std::vector<std::string> tables = {Table1(), Table2(), Table3(), Table4()};
  std::vector<std::string> figures;
  RecallAndRpeFigures(&figures);
  Table1RecallFigure(&figures);
  TrajectoryFigures(&figures);
  for (size_t i = 0; i < tables.size(); ++i) {
    NV_RETURN_IF_ERROR(WriteText(out_ / ("table" + std::to_string(i + 1) + ".md"), tables[i]));
  }
  NV_RETURN_IF_ERROR(WriteResultsJson(figures));
  NV_RETURN_IF_ERROR(WriteReadme(tables, figures));
  log_ << "tables: " << (out_ / "table1.md").string() << " .. table4.md, "
       << (out_ / "README.md").string() << "\n";
  return Status::Ok();
}

void ReportWriter::ResultsHeader() {
  results_["commit"] = commit_;
  results_["commit_dirty"] = dirty_;
  results_["mode"] = EvalModeName(in_.mode);
  results_["machine"] = {{"arch", machine_.arch},
                         {"cpu", machine_.cpu},
                         {"cores", machine_.cores},
                         {"kernel", machine_.kernel},
                         {"loadavg_at_report", loadavg_}};
  results_["plan"] = {{"start_s", plan_.start_s},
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
                      {"nerf_map", in_.nerf_map},
                      {"realism", plan_.realism},
                      {"seed", in_.seed}};
  for (const EnvChange& c : plan_.env_changes)
    results_["plan"]["env_changes"].push_back(
        {{"name", c.name}, {"scene", c.scene}, {"lighting", c.lighting}});
  for (const auto& [key, r] : in_.runs) {
    json& j = results_["runs"][key.first][key.second];
    if (!r.have) {
      j["error"] = r.error;
      continue;
    }
    j["timing"] = r.timing;
    if (r.none) j["eval_none"] = StripEval(*r.none);
    if (r.posyaw) j["eval_posyaw"] = StripEval(*r.posyaw);
  }
  for (const auto& [s, r] : in_.reloc) {
    json& j = results_["reloc"][s];
    if (!r.have) {
      j["error"] = r.error;
      continue;
    }
    j = r.summary;
    if (r.report) j["eval_none"] = StripEval(*r.report);
  }
}

// ---- Table I: descriptors ---------------------------------------------------

std::string ReportWriter::Table1() {
  std::ostringstream t1;
  t1 << "### Table I: descriptors (map rendered at 1/3 resolution, upscaled with FSRCNN x3; "
     << (HaveNerf() ? "renderer_nerf map, as in the paper"
                    : "renderer_mesh map (the oracle: no --nerf-map given)")
     << ")\n\n"
     << "In " << World() << ". ATE as rotation deg / position cm (RMSE, align none), " << span_
     << "; "
     << (plan_.descriptors.empty()
             ? std::string("no descriptor")
             : DescribeMapPreset(Preset("table1_" + plan_.descriptors.front())))
     << " (presets/table1_*.yaml). ✗ marks a failure as in the paper (ATE over 5 deg or 10 cm). "
     << "ms per extraction = the median describe time of a map update (live + rendered image) / 2; "
     << "matches and inliers per applied update, averaged over the sequences.";
  {
    // Table I runs may share the machine with other steps (--jobs): say so.
    int jobs_max = 0;
    for (const std::string& d : plan_.descriptors) {
      for (const std::string& sq : plan_.table1_sequences) {
        const RunRecord* r = Get("table1_" + d, sq);
        if (r && r->have) jobs_max = std::max(jobs_max, r->meta.value("jobs", 1));
      }
    }
    if (jobs_max > 1) {
      t1 << " These runs ran up to " << jobs_max << " steps at once on the " << machine_.cores
         << " cores (--jobs), so their ms are those of a loaded machine (see Table III for timings "
            "run alone).";
    }
    t1 << "\n\n";
  }
  t1 << "| Descriptor | ms / extraction | matches / update | inliers / update |";
  for (const std::string& s : plan_.table1_sequences) t1 << " " << s << " |";
  t1 << " Average |\n|---|---|---|---|";
  for (size_t i = 0; i <= plan_.table1_sequences.size(); ++i) t1 << "---|";
  t1 << "\n";
  // One row: `label`, the runs of `method`, results.json's table1.<key>.
  auto row = [&](const std::string& label, const std::string& method, const std::string& key) {
    std::vector<double> ms, matches, inliers;
    std::vector<const eval::EvalReport*> reps;
    std::string cells;
    for (const std::string& s : plan_.table1_sequences) {
      const RunRecord* r = Get(method, s);
      cells += " " + CellOf(r) + " |";
      if (r && r->have) {
        ms.push_back(JsonNum(r->timing, {"map", "stages_ms", "describe", "median"}) / 2.0);
        matches.push_back(JsonNum(r->timing, {"map", "matches_per_update"}));
        inliers.push_back(JsonNum(r->timing, {"map", "inliers_per_update"}));
        reps.push_back(&*r->none);
      }
    }
    t1 << "| " << label << " | " << Fixed(MeanOf(ms), 1) << " | " << Fixed(MeanOf(matches), 1)
       << " | " << Fixed(MeanOf(inliers), 1) << " |" << cells << " "
       << AverageCell(reps, plan_.table1_sequences.size()) << " |\n";
    results_["table1"][key] = {{"ms_per_extraction", MeanOf(ms)},
                               {"matches_per_update", MeanOf(matches)},
                               {"inliers_per_update", MeanOf(inliers)}};
  };
  for (const std::string& d : plan_.descriptors) row(d, "table1_" + d, d);
  // FSRCNN against bicubic (the paper's choice of upscaler), both with ORB.
  row("orb, bicubic x3 (no FSRCNN)", kTable1Bicubic, "orb_bicubic");
  return t1.str();
}

// ---- Table II: ATE per method and sequence ----------------------------------

std::string ReportWriter::Table2() {
  std::ostringstream t2;
  const std::string depth_map =
      HaveNerf() ? "renderer_nerf" : "renderer_mesh (no --nerf-map given)";
  const std::string map_span =
      plan_.duration_s > 0
          ? ", " + Fixed(plan_.duration_s, 0) + " s from " + Fixed(plan_.map_start_s, 0) + " s"
          : "";
  t2 << "### Table II: ATE per sequence (rotation deg / position cm, RMSE)\n\n"
     << "In " << World() << ". Map from the simulated " << plan_.map_sequence
     << " (default scene, 424x240" << map_span << ", ground-truth keyframe poses, "
     << plan_.keyframe_target << " keyframes wanted), "
     << "localization with --init gt on " << span_
     << ", evaluated with align none (the map frame is the "
     << "simulator's world); VIO only also with posyaw. Estimator presets "
     << (plan_.realism == kRealismClean ? "ar_table / ar_table_map"
                                        : "ar_table_d455 / ar_table_map_d455")
     << "; map updates (presets/map_sync.yaml): " << DescribeMapPreset(Preset("map_sync"))
     << ". ✗: ATE over 5 deg or 10 cm.\n\n";
  SeqHeader(plan_.sequences, t2, "Method", "Average");
  t2 << Table2Row("VIO only (align none)", "vio", false);
  t2 << Table2Row("VIO only (align posyaw)", "vio", true);
  if (HaveNerf()) {
    t2 << Table2Row("NeRF-VINS, renderer_nerf", "nerf", false);
  } else {
    t2 << "| NeRF-VINS, renderer_nerf |";
    for (size_t i = 0; i <= plan_.sequences.size(); ++i) t2 << " not run: no --nerf-map |";
    t2 << "\n";
  }
  t2 << Table2Row("NeRF-VINS, renderer_mesh (oracle)", "mesh", false);
  t2 << Table2Row("Keyframe baseline (renderer_keyframe)", "keyframe", false);
  t2 << Table2Row("Depth-aided NeRF-VINS (bearing_depth, " + depth_map + ")", "depth", false);
  t2 << RelocRow() << RelocNote() << Issue4Checks();
  return t2.str();
}

std::string ReportWriter::Table2Row(const std::string& label, const std::string& method,
                                    bool posyaw) const {
  std::ostringstream t2;
  t2 << "| " << label << " |";
  std::vector<const eval::EvalReport*> reps;
  for (const std::string& s : plan_.sequences) {
    const RunRecord* r = Get(method, s);
    if (r && r->have && (posyaw ? r->posyaw.has_value() : r->none.has_value())) {
      const eval::EvalReport& e = posyaw ? *r->posyaw : *r->none;
      t2 << " " << AteCell(e) << " |";
      reps.push_back(&e);
    } else {
      t2 << " " << CellOf(r) << " |";
    }
  }
  t2 << " " << AverageCell(reps, plan_.sequences.size()) << " |\n";
  return t2.str();
}

// ---- The relocalization baseline (Table II's last row) ----------------------

std::string ReportWriter::RelocRow() {
  std::ostringstream t2;
  t2 << "| Single-shot relocalization (PnP on " << plan_.reloc_every << "th frames) |";
  std::vector<const eval::EvalReport*> reps;
  int evaluated = 0, succeeded = 0;
  for (const std::string& s : plan_.sequences) {
    const RelocRecord& r = in_.reloc.at(s);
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
  std::string avg = reps.size() == plan_.sequences.size() ? AverageCell(reps, reps.size()) : "n/a";
  t2 << " " << avg << ", fail " << Fixed(fr, 0) << " % |\n";
  results_["table2"]["reloc_failure_rate_percent"] = fr;
  return t2.str();
}

std::string ReportWriter::RelocNote() const {
  std::ostringstream t2;
  t2 << "\nSingle-shot relocalization: for every " << plan_.reloc_every
     << "th frame, the 3 keyframes of the "
     << "keyframe map nearest to the VIO estimate, RGB + depth rendered at their poses with "
     << (HaveNerf() ? "renderer_nerf" : "renderer_mesh") << ", ORB matches, the rendered keypoints "
     << "back-projected with the depth, cv::solvePnPRansac, the best of the three kept. ATE over "
        "the "
     << "successful frames; a frame fails with no solution, < 15 inliers, or an error over 10 cm / "
        "5 deg "
     << "(then it is not in the ATE).\n";
  return t2.str();
}

// ---- Issue 4 acceptance figures (under Table II) ----------------------------

std::string ReportWriter::Issue4Checks() {
  std::ostringstream t2;
  std::vector<double> mesh_cm, mesh_deg, ratio;
  bool all = true;
  for (const std::string& s : plan_.sequences) {
    const RunRecord* m = Get("mesh", s);
    const RunRecord* v = Get("vio", s);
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
    t2 << "\nIssue 4 check (mesh oracle): average ATE " << Fixed(cm, 2) << " cm / " << Fixed(deg, 3)
       << " deg (target <= 1.0 cm, <= 0.3 deg): " << (cm <= 1.0 && deg <= 0.3 ? "met" : "NOT met")
       << "; worst ratio to VIO-only (align none) " << Fixed(worst, 3)
       << " (target <= 1/3): " << (worst <= 1.0 / 3.0 ? "met" : "NOT met") << ".\n";
    results_["issue4"]["mesh_avg_cm"] = cm;
    results_["issue4"]["mesh_avg_deg"] = deg;
    results_["issue4"]["mesh_worst_ratio_to_vio"] = worst;
  }
  // RPE growth: the largest segment with samples vs the first one, pooled.
  std::vector<double> first, last;
  double last_len = 0;
  for (const std::string& s : plan_.sequences) {
    const RunRecord* m = Get("mesh", s);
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
    t2 << "Bounded error (mesh oracle): RPE at " << Fixed(last_len, 1) << " m " << Fixed(b.rmse, 2)
       << " cm vs at " << Fixed(plan_.rpe_segments_m.front(), 1) << " m " << Fixed(a.rmse, 2)
       << " cm (ratio " << Fixed(b.rmse / a.rmse, 2)
       << ", issue 4 target at 8 m vs 1 m: <= 1.5).\n";
    results_["issue4"]["rpe_ratio"] = b.rmse / a.rmse;
    results_["issue4"]["rpe_ratio_lengths_m"] = {plan_.rpe_segments_m.front(), last_len};
  }
  return t2.str();
}

// ---- Table III: time per step -------------------------------------------------

std::string ReportWriter::Table3() {
  std::ostringstream t3;
  t3 << "### Table III: time per step, mean (median) ms per image, wall clock\n\n"
     << "Machine: " << machine_.arch << ", " << machine_.cpu << ", " << machine_.cores
     << " cores (std::thread::hardware_concurrency), " << machine_.kernel
     << ". Load average at the report: " << loadavg_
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
      const RunRecord* r = Get(c.method, d);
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
      results_["table3"][c.method][row.json_key] = {
          {"mean_ms", std::isfinite(s.mean) ? json(s.mean) : json(nullptr)},
          {"median_ms", std::isfinite(s.median) ? json(s.median) : json(nullptr)}};
    }
    t3 << "\n";
  }
  t3 << RealTimeLine();
  return t3.str();
}

/// The asynchronous run against VIO only on the first sequence ("" without both).
std::string ReportWriter::RealTimeLine() {
  const RunRecord* a = Get("async_mesh", plan_.sequences.front());
  const RunRecord* v = Get("vio", plan_.sequences.front());
  if (!(a && a->have && v && v->have)) return "";
  const double ma = JsonNum(a->timing, {"stages_ms", "wall", "vio_thread", "median"});
  const double mv = JsonNum(v->timing, {"stages_ms", "wall", "vio_thread", "median"});
  const double ca = JsonNum(a->timing, {"stages_ms", "cpu", "vio_thread", "median"});
  const double cv = JsonNum(v->timing, {"stages_ms", "cpu", "vio_thread", "median"});
  std::ostringstream t3;
  t3 << "\nReal time (" << plan_.sequences.front()
     << ", mesh + orb, worker thread): median VIO-thread ms " << Fixed(ma, 2) << " vs VIO only "
     << Fixed(mv, 2) << " (" << Signed(100.0 * (ma / mv - 1.0)) << " %; CPU time " << Fixed(ca, 2)
     << " vs " << Fixed(cv, 2) << ", " << Signed(100.0 * (ca / cv - 1.0))
     << " %; issue 4 target: within 10 %). Map updates applied at "
     << Fixed(JsonNum(a->timing, {"map", "rate_hz"}), 2) << " Hz (submitted "
     << Fixed(JsonNum(a->timing, {"map", "submitted"}), 0) << ", applied "
     << Fixed(JsonNum(a->timing, {"map", "applied"}), 0) << ", dropped "
     << Fixed(JsonNum(a->timing, {"map", "dropped"}), 0) << ", stale "
     << Fixed(JsonNum(a->timing, {"map", "stale"}), 0) << "); its ATE " << AteCell(*a->none)
     << " deg / cm.\n";
  results_["realtime"] = {{"vio_thread_median_ms_map_async", ma},
                          {"vio_thread_median_ms_vio", mv},
                          {"vio_thread_median_cpu_ms_map_async", ca},
                          {"vio_thread_median_cpu_ms_vio", cv},
                          {"map_rate_hz", JsonNum(a->timing, {"map", "rate_hz"})}};
  return t3.str();
}

// ---- Table IV: environment change ----------------------------------------------

std::string ReportWriter::Table4() {
  std::ostringstream t4;
  t4 << "### Table IV: environment change (map from the default scene; " << kEnvSequence
     << " simulated with another scene or lighting)\n\nIn " << World()
     << ". ATE rotation deg / position cm (RMSE, align none), " << span_
     << ". The default column repeats Table II. Columns: the scene changes whiteboard and "
        "table_moved"
     << (plan_.env_changes.size() > 2
             ? "; evening (dimmer, warmer light from another direction) and lamp (one point "
               "light, hard shadows) change the lighting of the default scene"
             : "")
     << ". The last row gives the share of frames whose image differs "
     << "from the default scene's (a change the camera never sees cannot affect the result).\n\n"
     << "| Method | default |";
  for (const EnvChange& c : plan_.env_changes) t4 << " " << c.name << " |";
  t4 << "\n|---|---|";
  for (size_t i = 0; i < plan_.env_changes.size(); ++i) t4 << "---|";
  t4 << "\n";
  std::vector<std::pair<std::string, std::string>> env_methods = {{"VIO only", "vio"}};
  if (HaveNerf()) env_methods.push_back({"NeRF-VINS, renderer_nerf", "nerf"});
  env_methods.push_back({"NeRF-VINS, renderer_mesh (oracle)", "mesh"});
  for (const auto& [label, m] : env_methods) {
    t4 << "| " << label << " | " << CellOf(Get(m, kEnvSequence)) << " |";
    for (const EnvChange& c : plan_.env_changes) {
      const RunRecord* r = Get(m, std::string(kEnvSequence) + "_" + c.name);
      t4 << " " << CellOf(r) << " |";
    }
    t4 << "\n";
  }
  if (!HaveNerf()) {
    t4 << "| NeRF-VINS, renderer_nerf |";
    for (size_t i = 0; i <= plan_.env_changes.size(); ++i) t4 << " not run: no --nerf-map |";
    t4 << "\n";
  }
  t4 << FramesShowingChange();
  t4 << "\nTargets: the mesh-oracle ATE <= 2.0 cm on each changed scene (issue 4); in the d455 "
        "world the NeRF map's <= 2.0 cm on each change (issue 13).\n";
  return t4.str();
}

/// How much of the segment sees the change: frames whose image differs from
/// the default-scene frame of the same stamp (every 5th frame compared).
std::string ReportWriter::FramesShowingChange() {
  std::ostringstream t4;
  t4 << "| Frames showing the change | - |";
  for (const EnvChange& c : plan_.env_changes) {
    const fs::path a = SimDatasetDir(out_, kEnvSequence) / "mav0" / "cam0" / "data";
    const fs::path b =
        SimDatasetDir(out_, std::string(kEnvSequence) + "_" + c.name) / "mav0" / "cam0" / "data";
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
    results_["table4"][c.name]["percent_frames_changed"] = pct;
  }
  t4 << "\n";
  return t4.str();
}

// ---- Figures ---------------------------------------------------------------------

void ReportWriter::Note(const Status& s, const std::string& name,
                        std::vector<std::string>* figures) const {
  if (s.ok()) {
    figures->push_back(name);
  } else {
    log_ << "warning: figure " << name << ": " << s.ToString() << "\n";
  }
}

/// figures/recall.png, rpe_trans.png and rpe_rot.png: every method of Table II.
void ReportWriter::RecallAndRpeFigures(std::vector<std::string>* figures) const {
  LabelledErrors recall_errs;
  std::vector<eval::BoxplotSeries> box_t, box_r;
  std::vector<std::string> groups;
  for (double L : plan_.rpe_segments_m) groups.push_back(Fixed(L, L < 1 ? 1 : 0) + " m");
  auto add_method = [&](const std::string& label, const std::string& method,
                        const std::vector<std::string>& seqs) {
    std::vector<double> errs;
    eval::BoxplotSeries bt{label, std::vector<std::vector<double>>(groups.size())};
    eval::BoxplotSeries br{label, std::vector<std::vector<double>>(groups.size())};
    for (const std::string& s : seqs) {
      const RunRecord* r = Get(method, s);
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
      const RelocRecord& r = in_.reloc.at(s);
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
  const std::vector<eval::RecallCurve> curves = RecallCurves(recall_errs);
  if (curves.empty()) return;
  eval::PlotOptions po;
  po.title = "Recall: % of poses within a position error (align none, " +
             std::string(EvalModeName(in_.mode)) + ")";
  Note(eval::WriteRecallPlot((out_ / "figures" / "recall.png").string(), curves, po),
       "figures/recall.png", figures);
  po.title = "RPE translation per segment length (align none)";
  po.y_label = "translation error [cm]";
  Note(eval::WriteBoxplot((out_ / "figures" / "rpe_trans.png").string(), groups, box_t, po),
       "figures/rpe_trans.png", figures);
  po.title = "RPE rotation per segment length (align none)";
  po.y_label = "rotation error [deg]";
  Note(eval::WriteBoxplot((out_ / "figures" / "rpe_rot.png").string(), groups, box_r, po),
       "figures/rpe_rot.png", figures);
}

/// figures/recall_table1.png: the descriptors of Table I.
void ReportWriter::Table1RecallFigure(std::vector<std::string>* figures) const {
  LabelledErrors e1;
  for (const std::string& d : plan_.descriptors) {
    std::vector<double> errs;
    for (const std::string& s : plan_.table1_sequences) {
      const RunRecord* r = Get("table1_" + d, s);
      if (r && r->have)
        errs.insert(errs.end(), r->none->trans_err_cm.begin(), r->none->trans_err_cm.end());
    }
    if (!errs.empty()) e1.push_back({d, errs});
  }
  const std::vector<eval::RecallCurve> c1 = RecallCurves(e1);
  if (c1.empty()) return;
  eval::PlotOptions po;
  po.title = "Table I descriptors: recall (1/3 render + FSRCNN, mesh map)";
  Note(eval::WriteRecallPlot((out_ / "figures" / "recall_table1.png").string(), c1, po),
       "figures/recall_table1.png", figures);
}

/// figures/trajectory_<method>_<first sequence>.png for VIO only, mesh and nerf.
void ReportWriter::TrajectoryFigures(std::vector<std::string>* figures) const {
  for (const char* m : {"vio", "mesh", "nerf"}) {
    const RunRecord* r = Get(m, plan_.sequences.front());
    if (!(r && r->have)) continue;
    const std::string name =
        std::string("figures/trajectory_") + m + "_" + plan_.sequences.front() + ".png";
    Note(eval::WriteTrajectoryPlot((out_ / name).string(), *r->none), name, figures);
  }
}

// ---- results.json and README.md ------------------------------------------------

Status ReportWriter::WriteResultsJson(const std::vector<std::string>& figures) {
  results_["figures"] = figures;
  if (Result<json> calls = ReadJson(out_ / "calls.json"); calls.ok()) results_["calls"] = *calls;
  results_["failures"] = in_.failures;
  results_["seconds_this_call"] =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - in_.call_start).count();
  std::ofstream f(out_ / "results.json");
  if (!f)
    return InvalidArgumentError((out_ / "results.json").string() + ": cannot open for writing");
  f << results_.dump(2, ' ', false, json::error_handler_t::replace) << "\n";
  return Status::Ok();
}

Status ReportWriter::WriteReadme(const std::vector<std::string>& tables,
                                 const std::vector<std::string>& figures) const {
  std::ostringstream rd;
  rd << "# paper_eval results (" << EvalModeName(in_.mode) << ")\n\n"
     << "- commit: `" << commit_ << "`"
     << (dirty_ ? " (with uncommitted changes in the working tree)" : "") << "\n"
     << "- machine: " << machine_.arch << ", " << machine_.cpu << ", " << machine_.cores
     << " cores, " << machine_.kernel << "; load average at the report " << loadavg_ << "\n"
     << "- world: " << World() << "\n"
     << "- protocol: map from the simulated " << plan_.map_sequence << ", localization on";
  for (const std::string& s : plan_.sequences) rd << " " << s;
  rd << " (" << span_ << "), --init gt, align none; simulator seed " << in_.seed << "\n"
     << "- report written " << UtcNow() << " by commit `" << commit_ << "`\n";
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
  if (!in_.nerf_map.empty()) rd << "- NeRF map: " << in_.nerf_map << "\n";
  if (!in_.failures.empty()) {
    rd << "\n## Failed steps\n\n";
    for (const std::string& f : in_.failures) rd << "- " << f << "\n";
  }
  rd << "\n";
  for (const std::string& t : tables) rd << t << "\n";
  rd << "## Figures\n\n";
  for (const std::string& f : figures) rd << "- [" << f << "](" << f << ")\n";
  rd << "\nAll numbers: results.json. Per run: "
        "runs/<method>/<dataset>.{txt,timing.json,eval_none.json,log}; "
     << "presets in presets/.\n";
  return WriteText(out_ / "README.md", rd.str());
}

}  // namespace

Status WriteReport(const ReportInput& in, std::ostream& log) {
  return ReportWriter(in, log).Write();
}

}  // namespace nerfvins::bench
