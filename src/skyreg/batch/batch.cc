#include "skyreg/batch/batch.h"

#include <fcntl.h>
#include <sys/file.h>
#include <glob.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <condition_variable>
#include <fstream>
#include <map>
#include <optional>
#include <set>
#include <sstream>
#include <thread>

#include "skyreg/camera/pointing.h"
#include "skyreg/image/image_io.h"
#include "skyreg/register/register.h"
#include "skyreg/register/register_io.h"
#include "skyreg/night/night.h"
#include "skyreg/night/night_io.h"
#include "skyreg/rig/rig.h"
#include "skyreg/solve/hints.h"
#include "skyreg/solve/solve_file.h"
#include "skyreg/solve/solve_json.h"
#include "skyreg/util/error.h"
#include "skyreg/util/json_fields.h"
#include "skyreg/util/json_read.h"
#include "skyreg/util/threads.h"
#include "skyreg/util/strings.h"
#include "skyreg/util/timer.h"
#include "skyreg/util/units.h"

namespace skyreg {
namespace fs = std::filesystem;

void BatchOptions::Check() const {
  solve.Check();
  SKYREG_REQUIRE(chain_length >= 1, "batch: chain_length must be >= 1, got " << chain_length);
  SKYREG_REQUIRE(std::isfinite(seed_max_move_deg) && seed_max_move_deg >= 0 && seed_max_move_deg <= 180,
                 "batch: seed_max_move_deg must be in [0, 180], got " << seed_max_move_deg);
  SKYREG_REQUIRE(std::isfinite(seed_pointing_tolerance_deg) && seed_pointing_tolerance_deg > 0 &&
                     seed_pointing_tolerance_deg <= 30,
                 "batch: seed_pointing_tolerance_deg must be in (0, 30], got " << seed_pointing_tolerance_deg);
  SKYREG_REQUIRE(std::isfinite(seed_focal_tolerance) && seed_focal_tolerance > 0 && seed_focal_tolerance < 0.5,
                 "batch: seed_focal_tolerance must be in (0, 0.5), got " << seed_focal_tolerance);
  SKYREG_REQUIRE(threads >= 0, "batch: threads must be >= 0, got " << threads);
  SKYREG_REQUIRE(jobs >= 0, "batch: jobs must be >= 0, got " << jobs);
  SKYREG_REQUIRE(shard_n >= 1 && shard_k >= 1 && shard_k <= shard_n,
                 "batch: shard must be K/N with 1 <= K <= N, got " << shard_k << "/" << shard_n);
}

namespace {

std::string AbsolutePath(const fs::path& path, const fs::path& base) {
  fs::path p = path.is_absolute() ? path : base / path;
  return fs::absolute(p).lexically_normal().string();
}

}  // namespace

std::vector<BatchFrame> ReadManifest(const fs::path& path) {
  std::ifstream in(path);
  SKYREG_REQUIRE(in, path.string() << ": cannot open the manifest");
  const fs::path base = fs::absolute(path).parent_path();
  std::vector<BatchFrame> frames;
  std::string line;
  int line_number = 0;
  while (std::getline(in, line)) {
    ++line_number;
    const size_t first = line.find_first_not_of(" \t\r");
    if (first == std::string::npos || line[first] == '#') continue;
    const size_t last = line.find_last_not_of(" \t\r");
    const std::string text = line.substr(first, last - first + 1);
    BatchFrame frame;
    if (text[0] == '{') {
      const nlohmann::json j = ParseJson(text, path.string() + ":" + std::to_string(line_number));
      if (j.contains("night")) {
        const std::string where = path.string() + ":" + std::to_string(line_number);
        for (const auto& item : j.items()) {
          SKYREG_REQUIRE(item.key() == "night" || item.key() == "attitude",
                         where << ": a night line is {\"night\": PATH, \"attitude\": \"tied\" or \"free\"}, not \""
                               << item.key() << "\"");
        }
        SKYREG_REQUIRE(j["night"].is_string(), where << ": \"night\" must be a rig file's path");
        const std::string attitude = j.contains("attitude") && j["attitude"].is_string()
                                         ? j["attitude"].get<std::string>()
                                         : (j.contains("attitude") ? "(not a string)" : "tied");
        ParseNightAttitude(attitude, where + ": \"attitude\"");
        frame.image = AbsolutePath(j["night"].get<std::string>(), base);
        frame.rig = true;
        frame.night_attitude = attitude;
        frame.camera = "night " + frame.image;
        frame.hints = nlohmann::json::object();
        frame.index = static_cast<int>(frames.size());
        frames.push_back(std::move(frame));
        continue;
      }
      if (j.contains("rig")) {
        SKYREG_REQUIRE(j.size() == 1 && j["rig"].is_string(),
                       path.string() << ":" << line_number << ": a rig line is {\"rig\": PATH} alone");
        frame.image = AbsolutePath(j["rig"].get<std::string>(), base);
        frame.rig = true;
        frame.camera = "rig " + frame.image;
        frame.hints = nlohmann::json::object();
        frame.index = static_cast<int>(frames.size());
        frames.push_back(std::move(frame));
        continue;
      }
      SKYREG_REQUIRE(j.contains("image") && j["image"].is_string(),
                     path.string() << ":" << line_number << ": the object needs \"image\" (or \"rig\" or \"night\"): a path");
      for (const auto& item : j.items()) {
        SKYREG_REQUIRE(item.key() == "image" || item.key() == "camera" || item.key() == "hints" || item.key() == "mask",
                       path.string() << ":" << line_number << ": unknown key \"" << item.key()
                                     << "\" (known: image, camera, hints, mask; or rig alone)");
      }
      frame.image = AbsolutePath(j["image"].get<std::string>(), base);
      if (j.contains("camera")) {
        SKYREG_REQUIRE(j["camera"].is_string(), path.string() << ":" << line_number << ": \"camera\" must be a string");
        frame.camera = j["camera"].get<std::string>();
      }
      if (j.contains("hints")) {
        SKYREG_REQUIRE(j["hints"].is_object(), path.string() << ":" << line_number << ": \"hints\" must be an object");
        // Checked now, so a bad manifest fails before any frame is solved.
        HintsFromJson(j["hints"], path.string() + ":" + std::to_string(line_number) + ": hints");
        frame.hints = j["hints"];
      }
      if (j.contains("mask")) {
        SKYREG_REQUIRE(j["mask"].is_string() && !j["mask"].get<std::string>().empty(),
                       path.string() << ":" << line_number << ": \"mask\" must be a path (a sky mask image)");
        frame.mask = AbsolutePath(j["mask"].get<std::string>(), base);
      }
    } else {
      frame.image = AbsolutePath(text, base);
    }
    if (frame.hints.is_null()) frame.hints = nlohmann::json::object();
    frame.index = static_cast<int>(frames.size());
    frames.push_back(std::move(frame));
  }
  SKYREG_REQUIRE(!frames.empty(), path.string() << ": the manifest lists no frames");
  return frames;
}

std::vector<BatchFrame> FramesFromPatterns(const std::vector<std::string>& patterns) {
  std::vector<BatchFrame> frames;
  for (const std::string& pattern : patterns) {
    glob_t g{};
    const int rc = glob(pattern.c_str(), 0, nullptr, &g);
    std::vector<std::string> matches;
    if (rc == 0) {
      for (size_t i = 0; i < g.gl_pathc; ++i) matches.emplace_back(g.gl_pathv[i]);
    }
    globfree(&g);
    SKYREG_REQUIRE(!matches.empty(), pattern << ": no file matches");
    std::sort(matches.begin(), matches.end());
    for (const std::string& m : matches) {
      BatchFrame frame;
      frame.image = AbsolutePath(m, fs::current_path());
      frame.hints = nlohmann::json::object();
      frame.index = static_cast<int>(frames.size());
      frames.push_back(std::move(frame));
    }
  }
  return frames;
}

void PlanChains(std::vector<BatchFrame>& frames, int chain_length) {
  SKYREG_REQUIRE(chain_length >= 1, "batch: chain_length must be >= 1, got " << chain_length);
  for (BatchFrame& f : frames) {
    if (!f.camera.empty()) continue;
    std::string instrument;
    try {
      if (!f.rig && fs::exists(f.image) && DetectImageFormat(f.image) == ImageFormat::kFits) {
        instrument = ReadFitsHeader(f.image).GetString("INSTRUME").value_or("");
      }
    } catch (const InputError&) {
      // An unreadable frame gets its own error line when solved; it chains by folder.
    }
    f.camera = !instrument.empty() ? "INSTRUME " + instrument
                                   : "folder " + fs::path(f.image).parent_path().string();
  }
  std::map<std::string, std::pair<int, int>> open;  // camera -> (its open chain, frames in it)
  std::map<std::string, int> last_index;
  int chains = 0;
  for (BatchFrame& f : frames) {
    auto it = open.find(f.camera);
    if (f.rig || it == open.end() || it->second.second >= chain_length) {
      f.chain = chains++;
      f.seed_from = -1;
      open[f.camera] = {f.chain, 1};
    } else {
      f.chain = it->second.first;
      f.seed_from = last_index[f.camera];
      ++it->second.second;
    }
    last_index[f.camera] = f.index;
  }
}

std::vector<BatchFrame> SelectShard(const std::vector<BatchFrame>& frames, int k, int n) {
  SKYREG_REQUIRE(n >= 1 && k >= 1 && k <= n, "batch: shard must be K/N with 1 <= K <= N, got " << k << "/" << n);
  std::vector<BatchFrame> out;
  for (const BatchFrame& f : frames) {
    SKYREG_CHECK(f.chain >= 0, "frames must be planned (PlanChains) before sharding");
    if (f.chain % n == k - 1) out.push_back(f);
  }
  return out;
}

namespace {

nlohmann::json PointingJson(const SolveHints& h) {
  if (h.mount) {
    return {{"az_deg", h.mount->az_rad * kRadToDeg}, {"el_deg", h.mount->el_rad * kRadToDeg},
            {"roll_deg", h.mount->roll_rad * kRadToDeg}};
  }
  if (h.equatorial) {
    return {{"ra_deg", h.equatorial->ra_rad * kRadToDeg}, {"dec_deg", h.equatorial->dec_rad * kRadToDeg},
            {"roll_deg", h.equatorial->roll_rad * kRadToDeg}};
  }
  return nullptr;
}

// The reported attitude of a pointing JSON as PointingJson writes it (mount: cam_from_enu;
// equatorial: cam_from_icrs); null = none. Checked reads: InputError naming `what` and the key.
bool ReportedAttitude(const nlohmann::json& p, const std::string& what, bool& horizontal,
                      Eigen::Quaterniond& q) {
  if (p.is_null()) return false;
  SKYREG_REQUIRE(p.is_object(), what << ": must be an object or null, got a " << p.type_name());
  const double roll = JsonNeedNumber(p, "roll_deg", what) * kDegToRad;
  if (p.contains("az_deg")) {
    horizontal = true;
    q = CamFromEnuFromMount({JsonNeedNumber(p, "az_deg", what) * kDegToRad,
                             JsonNeedNumber(p, "el_deg", what) * kDegToRad, roll});
    return true;
  }
  horizontal = false;
  q = CamFromIcrsFromEquatorial({JsonNeedNumber(p, "ra_deg", what) * kDegToRad,
                                 JsonNeedNumber(p, "dec_deg", what) * kDegToRad, roll});
  return true;
}

// Seeds `hints` from the previous frame's line (see the contract), read through the typed
// solve record (SolveRecordFromJson). Returns the seed record (null when not seeded, with the
// reason in why_not); `hints` is changed only when seeded. A malformed line throws InputError.
nlohmann::json Seed(const nlohmann::json& previous, SolveHints& hints, const BatchOptions& options,
                    std::string& why_not) {
  if (previous.is_null()) {
    why_not = "first frame of its chain";
    return nullptr;
  }
  SKYREG_REQUIRE(previous.is_object(), "previous line: must be an object, got a " << previous.type_name());
  const std::string from = JsonOptString(previous, "image");
  const std::string what = "the line of " + (from.empty() ? std::string("the previous frame") : from);
  if (!previous.value("solved", false) || !previous.contains("result")) {
    why_not = "previous frame not solved";
    return nullptr;
  }
  const SolveRecord prev = SolveRecordFromJson(previous["result"], what);
  if (!prev.solved) {
    why_not = "previous frame not solved";
    return nullptr;
  }
  bool prev_horizontal = false, cur_horizontal = false;
  Eigen::Quaterniond prev_reported, cur_reported;
  const bool prev_has = ReportedAttitude(previous.value("reported_pointing", nlohmann::json()),
                                         what + " reported_pointing", prev_horizontal, prev_reported);
  const bool cur_has = ReportedAttitude(PointingJson(hints), "reported pointing", cur_horizontal, cur_reported);
  SolveHints seeded_hints = hints;
  nlohmann::json record = {{"from", from}};
  if (!cur_has) {
    // No reported pointing (a blind frame): the previous solution itself, in ICRS, at the
    // unseeded pointing tolerance (the sky drifts 0.25 deg a minute past a fixed camera).
    seeded_hints.equatorial = EquatorialFromCamFromIcrs(prev.cam_from_icrs);
    seeded_hints.mount.reset();
    record["kind"] = "previous solution (no reported pointing)";
  } else {
    if (!prev_has || prev_horizontal != cur_horizontal || (prev_horizontal && !prev.cam_from_enu)) {
      why_not = "no comparable reported pointing";
      return nullptr;
    }
    const double moved_deg = RotationAngleBetween(prev_reported, cur_reported) * kRadToDeg;
    record["moved_deg"] = moved_deg;
    if (moved_deg > options.seed_max_move_deg) {
      record["seeded"] = false;
      record["why_not"] = "mount moved";
      return record;
    }
    const Eigen::Quaterniond prev_solved = prev_horizontal ? *prev.cam_from_enu : prev.cam_from_icrs;
    // The previous frame's pointing error, carried to this frame's reported pointing.
    const Eigen::Quaterniond seeded = (prev_solved * prev_reported.conjugate() * cur_reported).normalized();
    if (cur_horizontal) {
      seeded_hints.mount = MountFromCamFromEnu(seeded);
    } else {
      seeded_hints.equatorial = EquatorialFromCamFromIcrs(seeded);
    }
    record["kind"] = "pointing error of the previous frame";
  }
  const std::string source = "seeded from " + from;
  seeded_hints.pointing_source = source;
  if (prev.focal_mm) {
    seeded_hints.focal_mm = *prev.focal_mm;
    seeded_hints.focal_source = source;
    if (!seeded_hints.pixel_um && prev.pixel_um) {
      seeded_hints.pixel_um = *prev.pixel_um;
      seeded_hints.pixel_source = source;
    }
  }
  // A seeded solve is hinted: it needs a focal length and a pixel size. A blind solve of an
  // image without a pixel size has a focal length in pixels only: that frame is not seeded
  // and is solved as the options say (blind), rather than failing for want of a lens hint.
  if (!seeded_hints.focal_mm || !seeded_hints.pixel_um) {
    why_not = "no focal length in mm to seed with (the previous solution had no pixel size)";
    return nullptr;
  }
  hints = seeded_hints;
  record["seeded"] = true;
  return record;
}

// The job's thread budget goes to the views (frames of a night, cameras of a rig) solved at
// once, one detection thread each; returns the view count's budget.
int ViewThreads(SolveOptions* solve) {
  const int views = std::max(1, solve->detection.num_threads);
  solve->detection.num_threads = 1;
  return views;
}

// A night line ({"night": RIG, "attitude": ...}): one camera calibrated from all its frames.
void SolveNightLine(const BatchFrame& frame, const BatchOptions& options, const Catalog& catalog,
                    nlohmann::json& line) {
  NightOptions night_options;
  night_options.attitude = ParseNightAttitude(frame.night_attitude, frame.image + ": attitude");
  night_options.solve = options.solve;
  night_options.num_threads = ViewThreads(&night_options.solve);
  const NightResult result =
      CalibrateNight(NightFramesFromRig(ReadRigFile(frame.image)), catalog, night_options);
  line["solved"] = result.success;
  line["reason"] = result.success ? "calibrated" : result.message;
  line["summary"] = result.BriefReport();
  line["identified"] = result.registration.summary.joint_stars;
  line["rms_residual_px"] = result.registration.summary.joint_rms_px;
  line["night"] = NightToJson(result);
}

// A rig line ({"rig": RIG}): the rig registered.
void SolveRigLine(const BatchFrame& frame, const BatchOptions& options, const Catalog& catalog,
                  nlohmann::json& line) {
  const Rig rig = ReadRigFile(frame.image);
  RegisterOptions register_options;
  register_options.solve = options.solve;
  register_options.num_threads = ViewThreads(&register_options.solve);
  const RegistrationResult result = RegisterRig(rig, catalog, register_options);
  line["rig"] = true;
  line["solved"] = result.summary.success;
  line["reason"] = result.summary.success ? "registered" : result.summary.message;
  line["summary"] = result.summary.BriefReport();
  line["identified"] = result.summary.joint_stars;
  line["rms_residual_px"] = result.summary.joint_rms_px;
  line["registration"] = RegistrationToJson(result, rig);
}

// An image line: the frame solved, seeded from the previous line of its chain when it can be.
void SolveImageLine(const BatchFrame& frame, const nlohmann::json& previous, const BatchOptions& options,
                    const Catalog& catalog, SkyMaskCache* masks, nlohmann::json& line) {
  // The manifest's hints over the FITS header's (the one reader, solve/hints.h).
  const SolveHints own = HintsForImageFile(HintsFromJson(frame.hints, frame.image + ": manifest hints"), frame.image);
  line["reported_pointing"] = PointingJson(own);
  const Image image = ReadImage(frame.image);
  SolveHints hints = own;
  std::string why_not;
  nlohmann::json seed;
  try {
    seed = Seed(previous, hints, options, why_not);
  } catch (const InputError& e) {
    // A bad previous line (damaged, hand-edited, another version's) costs only the seed:
    // this frame is solved unseeded and its line says why.
    hints = own;
    seed = nullptr;
    why_not = std::string("bad seed (solved unseeded): ") + e.what();
  } catch (const nlohmann::json::exception& e) {
    hints = own;
    seed = nullptr;
    why_not = std::string("bad seed (solved unseeded): ") + e.what();
  }
  const bool seeded = seed.is_object() && seed.value("seeded", false);
  SolveFileOptions file_options;
  file_options.solve = options.solve;
  file_options.always_fit_wcs = true;  // its figures go into the line
  file_options.deeper_catalogs = options.deeper_catalogs;
  // The line's own mask over the run's (--mask), read once per run (SkyMaskCache).
  if (frame.mask.empty()) {
    file_options.sky_mask = options.sky_mask;
  } else if (masks) {
    file_options.sky_mask = masks->Get(frame.mask);
  } else {
    file_options.sky_mask = std::make_shared<const SkyMask>(ReadSkyMask(frame.mask));
  }
  if (seeded) {
    file_options.solve.mode = SolveMode::kHinted;
    if (seed.contains("moved_deg")) file_options.solve.pointing_tolerance_deg = options.seed_pointing_tolerance_deg;
    file_options.solve.focal_tolerance = options.seed_focal_tolerance;
  }
  SolveFileResult file = SolveLoadedImage(image, frame.image, hints, catalog, file_options);
  if (seeded && !file.result.solved) {
    seed["retried_unseeded"] = true;
    seed["seeded_reason"] = file.result.summary.reason;
    file_options.solve = options.solve;
    file = SolveLoadedImage(image, frame.image, own, catalog, file_options);
  }
  if (seed.is_null()) seed = {{"seeded", false}, {"why_not", why_not}};
  line["seed"] = seed;
  nlohmann::json doc = std::move(file.document);
  if (!options.stars) doc.erase("stars");
  line["solved"] = file.result.solved;
  line["reason"] = file.result.summary.reason;
  line["summary"] = file.result.summary.BriefReport();
  line["identified"] = file.result.summary.identified;
  line["rms_residual_px"] = file.result.summary.rms_residual_px;
  line["result"] = std::move(doc);
}

}  // namespace

std::shared_ptr<const SkyMask> SkyMaskCache::Get(const std::string& path) {
  std::promise<std::shared_ptr<const SkyMask>> read;
  std::shared_future<std::shared_ptr<const SkyMask>> mask;
  bool first = false;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    auto it = masks_.find(path);
    if (it == masks_.end()) {
      it = masks_.emplace(path, read.get_future().share()).first;
      first = true;
    }
    mask = it->second;
  }
  if (first) {
    // Read outside the lock: other paths are not held up; Get of this one waits on `mask`.
    try {
      read.set_value(std::make_shared<const SkyMask>(ReadSkyMask(path)));
    } catch (...) {
      read.set_exception(std::current_exception());
    }
  }
  return mask.get();
}

nlohmann::json SolveFrame(const BatchFrame& frame, const nlohmann::json& previous,
                          const BatchOptions& options, const Catalog& catalog, SkyMaskCache* masks) {
  const Stopwatch watch;
  nlohmann::json line = {{"image", frame.image}, {"solved", false}, {"camera", frame.camera},
                         {"index", frame.index}, {"chain", frame.chain}};
  try {
    if (frame.rig && !frame.night_attitude.empty()) {
      SolveNightLine(frame, options, catalog, line);
    } else if (frame.rig) {
      SolveRigLine(frame, options, catalog, line);
    } else {
      SolveImageLine(frame, previous, options, catalog, masks, line);
    }
  } catch (const InputError& e) {
    line["solved"] = false;
    line["reason"] = "error";
    line["error"] = e.what();
  } catch (const InternalError& e) {
    // A bug met on one frame must not stop a night's run: the line says so, loudly.
    line["solved"] = false;
    line["reason"] = "internal error";
    line["error"] = e.what();
  }
  line["time_ms"] = watch.ElapsedMs();
  return line;
}

namespace {

// The frame a line is for: "image", or the exact bytes of "image_bytes_hex" when the path is
// not UTF-8 (Append writes both; "image" then has U+FFFD in place of the invalid bytes).
std::optional<std::string> LineKey(const nlohmann::json& j) {
  if (!j.is_object()) return std::nullopt;
  if (auto hex = j.find("image_bytes_hex"); hex != j.end() && hex->is_string()) {
    if (std::optional<std::string> bytes = BytesFromHex(hex->get<std::string>())) return bytes;
  }
  if (auto image = j.find("image"); image != j.end() && image->is_string()) {
    return image->get<std::string>();
  }
  return std::nullopt;
}

// Calls `visit(key, line)` for every complete line of every *.jsonl in `dir` (sorted by
// name), streaming: one line in memory at a time. A last line without its newline (cut by a
// kill or a full disk) and lines that do not parse are skipped.
void ForEachResultLine(const fs::path& dir,
                       const std::function<void(std::string, nlohmann::json)>& visit) {
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) return;
  std::vector<fs::path> files;
  for (const fs::directory_entry& e : fs::directory_iterator(dir, ec)) {
    if (e.is_regular_file(ec) && e.path().extension() == ".jsonl") files.push_back(e.path());
  }
  std::sort(files.begin(), files.end());
  std::string text;
  for (const fs::path& file : files) {
    std::ifstream in(file, std::ios::binary);
    while (std::getline(in, text)) {
      if (in.eof()) break;  // no newline after it: a cut last line, not done
      try {
        nlohmann::json j = ParseJson(text, file.string());
        if (std::optional<std::string> key = LineKey(j)) visit(std::move(*key), std::move(j));
      } catch (const InputError&) {  // not JSON, or nested too deep: not a result
      }
    }
  }
}

// What a resume keeps of a line: all of it but the registration document and, in the solve
// document, the per-star lists and any other long array (kept lists are bounded); what the seed
// reads (SolveRecordFromJson: attitude, camera, hints, rms, ...) and the summary table reads
// stays. A few kB a frame instead of the whole line.
nlohmann::json ResumeRecord(nlohmann::json line) {
  line.erase("registration");
  if (auto result = line.find("result"); result != line.end() && result->is_object()) {
    result->erase("stars");
    for (auto it = result->begin(); it != result->end();) {
      if (it->is_array() && it->size() > 32) {
        it = result->erase(it);
      } else {
        ++it;
      }
    }
  }
  return line;
}

}  // namespace

std::map<std::string, nlohmann::json> ReadResults(const fs::path& dir) {
  std::map<std::string, nlohmann::json> out;
  ForEachResultLine(dir, [&](std::string key, nlohmann::json line) { out[key] = std::move(line); });
  return out;
}

std::map<std::string, nlohmann::json> ReadResumeState(const fs::path& dir,
                                                      const std::vector<BatchFrame>& frames) {
  std::set<std::string_view> wanted;
  for (const BatchFrame& f : frames) wanted.insert(f.image);
  // Pass 1: which frames are done (keys only).
  std::map<std::string, nlohmann::json> out;
  ForEachResultLine(dir, [&](std::string key, nlohmann::json) {
    if (wanted.count(key)) out.emplace(std::move(key), nullptr);
  });
  // The done frames whose next frame in the chain is still to do: their lines seed it.
  std::map<int, const BatchFrame*> by_index;
  for (const BatchFrame& f : frames) by_index[f.index] = &f;
  std::set<std::string_view> seeds;
  for (const BatchFrame& f : frames) {
    if (f.seed_from < 0 || out.count(f.image)) continue;
    auto it = by_index.find(f.seed_from);
    if (it != by_index.end() && out.count(it->second->image)) seeds.insert(it->second->image);
  }
  // Pass 2: those lines (a later line for an image replaces an earlier one, as in pass 1).
  if (!seeds.empty()) {
    ForEachResultLine(dir, [&](std::string key, nlohmann::json line) {
      if (seeds.count(key)) out[key] = ResumeRecord(std::move(line));
    });
  }
  return out;
}

std::vector<nlohmann::json> ReadSummaryLines(const fs::path& dir,
                                             const std::vector<BatchFrame>& frames) {
  std::map<std::string_view, size_t> slot;
  for (size_t i = 0; i < frames.size(); ++i) slot.emplace(frames[i].image, i);
  std::vector<nlohmann::json> kept(frames.size());
  ForEachResultLine(dir, [&](std::string key, nlohmann::json line) {
    auto it = slot.find(key);
    if (it == slot.end()) return;
    nlohmann::json small = nlohmann::json::object();
    small["solved"] = line.value("solved", false);
    for (const char* field : {"reason", "rms_residual_px", "time_ms"}) {
      if (auto f = line.find(field); f != line.end() && (f->is_string() || f->is_number()))
        small[field] = std::move(*f);
    }
    if (auto seed = line.find("seed"); seed != line.end() && seed->is_object())
      small["seed"] = {{"seeded", seed->value("seeded", false)}};
    kept[it->second] = std::move(small);
  });
  std::vector<nlohmann::json> out;
  for (nlohmann::json& j : kept) {
    if (!j.is_null()) out.push_back(std::move(j));
  }
  return out;
}

ResultsWriter::ResultsWriter(const fs::path& path) : path_(path) {
  if (path.has_parent_path()) fs::create_directories(path.parent_path());
  fd_ = ::open(path.c_str(), O_RDWR | O_CREAT | O_APPEND | O_CLOEXEC, 0644);
  SKYREG_REQUIRE(fd_ >= 0, path.string() << ": cannot open for appending: " << std::strerror(errno));
  // One writer per results file: a second run on the same --out (and shard) would solve every
  // frame again and write every line twice. The lock goes with the descriptor (a killed run
  // releases it).
  if (::flock(fd_, LOCK_EX | LOCK_NB) != 0) {
    const int error = errno;
    ::close(fd_);
    fd_ = -1;
    SKYREG_REQUIRE(error != EWOULDBLOCK,
                   path.string() << ": another skyreg batch is writing this file (it holds its "
                                    "lock); wait for it to finish (a rerun then resumes) or give "
                                    "another --out");
    SKYREG_REQUIRE(false, path.string() << ": cannot lock: " << std::strerror(error));
  }
  // A line cut by a kill or a full disk (no final newline) is removed: its frame was not
  // finished. Only the file's tail is read.
  const off_t size = ::lseek(fd_, 0, SEEK_END);
  if (size > 0) {
    char last = '\n';
    SKYREG_REQUIRE(::pread(fd_, &last, 1, size - 1) == 1,
                   path.string() << ": cannot read: " << std::strerror(errno));
    if (last != '\n') {
      off_t keep = 0;
      std::vector<char> block(1 << 16);
      for (off_t end = size; end > 0 && keep == 0;) {
        const off_t begin = std::max<off_t>(0, end - static_cast<off_t>(block.size()));
        const ssize_t got = ::pread(fd_, block.data(), static_cast<size_t>(end - begin), begin);
        SKYREG_REQUIRE(got == end - begin, path.string() << ": cannot read: " << std::strerror(errno));
        for (ssize_t i = got - 1; i >= 0; --i) {
          if (block[static_cast<size_t>(i)] == '\n') {
            keep = begin + i + 1;
            break;
          }
        }
        end = begin;
      }
      SKYREG_REQUIRE(::ftruncate(fd_, keep) == 0,
                     path.string() << ": cannot remove the cut last line: " << std::strerror(errno));
      warning_ = path.string() + ": the last line was cut (" + std::to_string(size - keep) +
                 " bytes without a newline: a killed run or a full disk); removed, its frame "
                 "is solved again";
    }
  }
}

ResultsWriter::~ResultsWriter() {
  if (fd_ >= 0) ::close(fd_);
}

void ResultsWriter::Append(const nlohmann::json& line_in) {
  // A file name that is not UTF-8 cannot be a JSON string: "image" gets U+FFFD for the bad
  // bytes and "image_bytes_hex" the exact bytes (the resume key); no dump may throw.
  const nlohmann::json* line = &line_in;
  nlohmann::json copy;
  if (auto image = line_in.find("image");
      image != line_in.end() && image->is_string() && !IsValidUtf8(image->get_ref<const std::string&>())) {
    copy = line_in;
    copy["image_bytes_hex"] = HexBytes(image->get_ref<const std::string&>());
    line = &copy;
  }
  const std::string text =
      DumpJson(*line) + "\n";
  std::lock_guard<std::mutex> lock(mutex_);
  // The line is written whole or not at all: a short write (disk full) is retried, and when
  // the rest cannot be written the part that was is cut off again (we hold the file's lock, so
  // its end is ours).
  const off_t start = ::lseek(fd_, 0, SEEK_END);
  size_t written = 0;
  while (written < text.size()) {
    const ssize_t n = ::write(fd_, text.data() + written, text.size() - written);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) {
      const int error = n < 0 ? errno : ENOSPC;
      if (start >= 0 && written > 0) (void)::ftruncate(fd_, start);
      SKYREG_REQUIRE(false, path_.string() << ": write failed (" << std::strerror(error)
                                           << "); the line was not written");
    }
    written += static_cast<size_t>(n);
  }
}

BatchRunSummary RunBatch(const std::vector<BatchFrame>& frames,
                         const std::map<std::string, nlohmann::json>& done,
                         const BatchOptions& options,
                         const Catalog& catalog,
                         ResultsWriter& writer,
                         const std::atomic<bool>& stop,
                         const std::function<void(const BatchProgress&)>& progress) {
  const BatchLineSink append = [&writer](const nlohmann::json& line) { writer.Append(line); };
  return RunBatch(frames, done, options, catalog, append, stop, progress);
}

BatchRunSummary RunBatch(const std::vector<BatchFrame>& frames,
                         const std::map<std::string, nlohmann::json>& done,
                         const BatchOptions& options_in,
                         const Catalog& catalog,
                         const BatchLineSink& append,
                         const std::atomic<bool>& stop,
                         const std::function<void(const BatchProgress&)>& progress) {
  options_in.Check();
  const Stopwatch watch;
  BatchRunSummary summary;
  summary.frames = static_cast<int>(frames.size());
  // Chains in order of their first frame; each is one unit of work.
  std::vector<std::vector<const BatchFrame*>> chains;
  std::map<int, size_t> chain_slot;
  int to_do = 0;
  for (const BatchFrame& f : frames) {
    auto it = chain_slot.find(f.chain);
    if (it == chain_slot.end()) {
      it = chain_slot.emplace(f.chain, chains.size()).first;
      chains.emplace_back();
    }
    chains[it->second].push_back(&f);
    if (done.count(f.image)) {
      ++summary.skipped;
    } else {
      ++to_do;
    }
  }
  const int budget = ClampThreads(options_in.threads);
  int jobs = options_in.jobs > 0 ? ClampThreads(options_in.jobs) : budget;
  jobs = std::max(1, std::min<int>(jobs, static_cast<int>(chains.size())));
  BatchOptions options = options_in;
  options.solve.detection.num_threads = std::max(1, budget / jobs);
  options.solve.calibration.num_threads = 1;
  summary.jobs = jobs;
  summary.detect_threads = options.solve.detection.num_threads;

  std::mutex mutex;  // guards next_chain, progress state and the callback
  size_t next_chain = 0;
  BatchProgress state;
  state.total = to_do;
  state.skipped = summary.skipped;
  std::vector<std::exception_ptr> errors(jobs);
  SkyMaskCache masks;  // the manifest lines' own masks, each read once in this run
  auto worker = [&](int job) {
    try {
      for (;;) {
        size_t c;
        {
          std::lock_guard<std::mutex> lock(mutex);
          if (stop.load() || next_chain >= chains.size()) return;
          c = next_chain++;
        }
        nlohmann::json previous;  // the line of the chain's previous frame
        for (const BatchFrame* f : chains[c]) {
          auto it = done.find(f->image);
          if (it != done.end()) {
            previous = it->second;
            continue;
          }
          if (stop.load()) return;
          nlohmann::json line = SolveFrame(*f, f->seed_from >= 0 ? previous : nlohmann::json(), options, catalog, &masks);
          append(line);
          std::lock_guard<std::mutex> lock(mutex);
          ++state.done;
          if (line.value("solved", false)) ++state.solved;
          state.elapsed_s = watch.ElapsedS();
          state.line = &line;
          if (progress) progress(state);
          state.line = nullptr;
          previous = std::move(line);
        }
      }
    } catch (...) {
      errors[job] = std::current_exception();
    }
  };
  RunOnThreads(jobs, worker);
  for (const std::exception_ptr& e : errors) {
    if (e) std::rethrow_exception(e);
  }
  summary.done = state.done;
  summary.interrupted = stop.load() && state.done < to_do;
  summary.elapsed_s = watch.ElapsedS();
  return summary;
}

std::string SummaryTable(const std::vector<nlohmann::json>& lines) {
  int solved = 0;
  std::map<std::string, int> reasons;
  std::vector<double> rms, times;
  int seeded = 0;
  for (const nlohmann::json& l : lines) {
    if (l.value("solved", false)) {
      ++solved;
      rms.push_back(l.value("rms_residual_px", 0.0));
    } else {
      ++reasons[l.value("reason", std::string("unknown"))];
    }
    if (l.contains("seed") && l["seed"].value("seeded", false)) ++seeded;
    times.push_back(l.value("time_ms", 0.0));
  }
  auto median = [](std::vector<double> v) {
    if (v.empty()) return std::nan("");
    std::sort(v.begin(), v.end());
    const size_t n = v.size();
    return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
  };
  std::ostringstream os;
  char buf[160];
  const int n = static_cast<int>(lines.size());
  std::snprintf(buf, sizeof buf, "  %-34s %8d\n", "frames", n);
  os << buf;
  std::snprintf(buf, sizeof buf, "  %-34s %8d  (%.1f %%)\n", "solved", solved, n ? 100.0 * solved / n : 0.0);
  os << buf;
  std::snprintf(buf, sizeof buf, "  %-34s %8d\n", "  of them seeded from the previous", seeded);
  os << buf;
  for (const auto& [reason, count] : reasons) {
    const std::string label = "not solved: " + reason.substr(0, 22);
    std::snprintf(buf, sizeof buf, "  %-34s %8d\n", label.c_str(), count);
    os << buf;
  }
  std::snprintf(buf, sizeof buf, "  %-34s %8.3f px\n", "median rms residual (solved)", median(rms));
  os << buf;
  std::snprintf(buf, sizeof buf, "  %-34s %8.1f ms\n", "median time per frame (one job)", median(times));
  os << buf;
  return os.str();
}

}  // namespace skyreg
