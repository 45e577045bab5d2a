// skyreg/serve/nova_server.cc: see nova_server.h.
#include "skyreg/serve/nova_server.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <condition_variable>
#include <cstdio>
#include <cstdlib>
#include <deque>
#include <map>
#include <memory>
#include <mutex>
#include <nlohmann/json.hpp>
#include <optional>
#include <set>
#include <thread>
#include <vector>

#include "skyreg/catalog/catalog.h"
#include "skyreg/dropin/solve_field.h"
#include "skyreg/dropin/star_table.h"
#include "skyreg/dropin/wcs_info.h"
#include "skyreg/image/image_io.h"
#include "skyreg/serve/job_products.h"
#include "skyreg/serve/job_store.h"
#include "skyreg/serve/multipart_stream.h"
#include "skyreg/serve/session_store.h"
#include "skyreg/serve/web_page.h"
#include "skyreg/solve/catalog_depth.h"
#include "skyreg/solve/blind_source.h"
#include "skyreg/util/error.h"
#include "skyreg/util/json_read.h"
#include "skyreg/util/paths.h"

// After every header that includes Eigen: httplib.h brings in <resolv.h>, whose `_res` macro
// breaks Eigen's parameter names.
#include <httplib.h>

namespace skyreg {

namespace fs = std::filesystem;
using nlohmann::json;

void ServeOptions::Check() const {
  if (bind.empty()) throw InputError("--bind: expected an address (e.g. 127.0.0.1), got nothing");
  if (port < 0 || port > 65535) throw InputError("--port: expected 0..65535, got " + std::to_string(port));
  if (!IsLoopbackAddress(bind) && api_key.empty()) {
    throw InputError("--bind " + bind + ": a non-local address needs --api-key KEY (clients log in with it)");
  }
  if (jobs < 0 || jobs > 256) throw InputError("--jobs: expected 0..256, got " + std::to_string(jobs));
  if (max_upload_bytes < 1024 || max_upload_bytes > (int64_t{1} << 34)) {
    throw InputError("--max-upload-mb: expected a size from 1 kB to 16 GB");
  }
  if (!(session_lifetime_days > 0 && session_lifetime_days <= 36500)) {
    throw InputError("--session-days: expected a lifetime above 0 and at most 36500 days");
  }
  if (max_sessions < 1 || max_sessions > 1000000) {
    throw InputError("--max-sessions: expected 1..1000000, got " + std::to_string(max_sessions));
  }
  if (max_queued_jobs < 1 || max_queued_jobs > 1000000) {
    throw InputError("--max-queued: expected 1..1000000, got " + std::to_string(max_queued_jobs));
  }
  if (http_threads < 1 || http_threads > 256) {
    throw InputError("http_threads: expected 1..256, got " + std::to_string(http_threads));
  }
}

fs::path DefaultServeDataDir() {
  const char* xdg = std::getenv("XDG_DATA_HOME");
  if (xdg != nullptr && xdg[0] == '/') return fs::path(xdg) / "skyreg" / "serve";
  const char* home = std::getenv("HOME");
  if (home != nullptr && home[0] == '/') return fs::path(home) / ".local" / "share" / "skyreg" / "serve";
  throw InputError("--data: no default (neither XDG_DATA_HOME nor HOME is an absolute path); give --data DIR");
}

bool IsLoopbackAddress(const std::string& address) {
  return address == "localhost" || address == "::1" || address.rfind("127.", 0) == 0;
}

namespace {

json ErrorJson(const std::string& message) { return {{"status", "error"}, {"errormessage", message}}; }

void Reply(httplib::Response& res, const json& body, int status = 200) {
  res.status = status;
  res.set_content(body.dump(), "application/json");
}

// A request-json text as a JSON object (nullopt and *error when it is not one).
std::optional<json> ParseRequestJson(const std::string& text, std::string* error) {
  try {
    json j = ParseJson(text, "request-json");
    if (!j.is_object()) {
      *error = "request-json: expected a JSON object";
      return std::nullopt;
    }
    return j;
  } catch (const InputError& e) {
    *error = std::string("failed to parse JSON: ") + e.what();
    return std::nullopt;
  }
}

// The request-json of a POST: a urlencoded form field or a multipart part.
std::optional<json> RequestJson(const httplib::Request& req, std::string* error) {
  if (req.has_param("request-json")) return ParseRequestJson(req.get_param_value("request-json"), error);
  if (req.has_file("request-json")) return ParseRequestJson(req.get_file_value("request-json").content, error);
  *error = "no json: the form field 'request-json' is missing";
  return std::nullopt;
}

// The same for a body read by the handler itself (url_upload's star lists: cpp-httplib's
// compiled library refuses urlencoded forms over 8 kB, CPPHTTPLIB_FORM_URL_ENCODED_PAYLOAD_MAX_LENGTH,
// and astroquery sends the centroids as one). At most `max_bytes`; *too_big when more came.
std::optional<json> RequestJsonFromBody(const httplib::Request& req, const httplib::ContentReader& reader,
                                        size_t max_bytes, bool* too_big, std::string* error) {
  std::string text;
  bool found = false;
  if (req.is_multipart_form_data()) {
    bool in_json = false;
    reader(
        [&](const httplib::MultipartFormData& part) {
          in_json = part.name == "request-json";
          found = found || in_json;
          return true;
        },
        [&](const char* data, size_t n) {
          if (in_json) text.append(data, n);
          *too_big = text.size() > max_bytes;
          return !*too_big;
        });
  } else {
    std::string body;
    reader([&](const char* data, size_t n) {
      body.append(data, n);
      *too_big = body.size() > max_bytes;
      return !*too_big;
    });
    httplib::Params params;
    httplib::detail::parse_query_text(body, params);
    const auto it = params.find("request-json");
    found = it != params.end();
    if (found) text = it->second;
  }
  if (*too_big) {
    *error = "request larger than the server's limit";
    return std::nullopt;
  }
  if (!found) {
    *error = "no json: the form field 'request-json' is missing";
    return std::nullopt;
  }
  return ParseRequestJson(text, error);
}

// A client's file name as data: at most 256 characters, control characters dropped.
std::string CleanFilename(const std::string& name) {
  std::string out;
  for (char c : name) {
    if (static_cast<unsigned char>(c) >= 32 && c != 127) out += c;
    if (out.size() >= 256) break;
  }
  return out;
}

// A job id from a route's (\d+): 1..9 digits, else nullopt (a 404).
std::optional<int> IdFromMatch(const httplib::Request& req) {
  const std::string text = req.matches[1];
  if (text.empty() || text.size() > 9) return std::nullopt;
  return std::stoi(text);
}

std::optional<double> NumberSetting(const json& settings, const char* key) {
  if (!settings.contains(key)) return std::nullopt;
  const json& v = settings[key];
  if (v.is_number()) return v.get<double>();
  if (v.is_string()) {
    char* end = nullptr;
    const std::string s = v.get<std::string>();
    const double d = std::strtod(s.c_str(), &end);
    if (end != s.c_str() && *end == '\0' && std::isfinite(d)) return d;
  }
  return std::nullopt;
}

// nova's settings as solve-field's arguments (scale hints, star-list size).
SolveFieldArgs ArgsForJob(const JobStore& store, const JobRecord& job) {
  SolveFieldArgs a;
  a.inputs = {store.UploadPath(job.id).string()};
  a.wcs = store.OutputPath(job.id, "wcs.fits").string();
  // new.fits and annotated.png are made when first asked for (MakeProduct): the status says
  // "success" as soon as the WCS exists (tools/latency_bench.py, docs/serve.md).
  a.new_fits = "none";
  a.corr = store.OutputPath(job.id, "corr.fits").string();
  a.rdls = store.OutputPath(job.id, "rdls.fits").string();
  a.solved = "none";
  a.overwrite = true;
  const json& s = job.settings;
  if (s.contains("scale_units") && s["scale_units"].is_string()) a.scale_units = s["scale_units"].get<std::string>();
  const std::string type = s.contains("scale_type") && s["scale_type"].is_string() ? s["scale_type"].get<std::string>() : "ul";
  if (type == "ev") {
    const auto est = NumberSetting(s, "scale_est"), err = NumberSetting(s, "scale_err");
    if (est && err && *est > 0 && *err >= 0 && *err < 100) {
      a.scale_low = *est * (1 - *err / 100);
      a.scale_high = *est * (1 + *err / 100);
    }
  } else {
    a.scale_low = NumberSetting(s, "scale_lower");
    a.scale_high = NumberSetting(s, "scale_upper");
  }
  const auto w = NumberSetting(s, "image_width"), h = NumberSetting(s, "image_height");
  if (w && *w >= 1 && *w <= 1e6) a.width = static_cast<int>(*w);
  if (h && *h >= 1 && *h <= 1e6) a.height = static_cast<int>(*h);
  return a;
}

// nova's calibration object of a solved job's WCS file (net/wcs.py TanWCS; nova_server.h).
json CalibrationJson(const WcsSolution& wcs, const fs::path& wcs_path) {
  const FieldInfo info = FieldInfoFromCards(wcs.HeaderCards(), wcs_path.string());
  return {{"ra", info.ra_center_deg},
          {"dec", info.dec_center_deg},
          {"radius", info.pixscale_arcsec * std::hypot(info.imagew, info.imageh) / 2 / 3600},
          {"pixscale", info.pixscale_arcsec},
          {"orientation", info.orientation_deg},
          {"parity", static_cast<double>(info.parity)},
          {"width_arcsec", info.imagew * info.pixscale_arcsec},
          {"height_arcsec", info.imageh * info.pixscale_arcsec}};
}

// The "x" and "y" arrays of a star-list request: "" when good, else what is wrong.
std::string ReadCentroids(const json& j, std::vector<double>* x, std::vector<double>* y) {
  constexpr size_t kMaxStars = 100000;
  const json &jx = j["x"], &jy = j["y"];
  if (!jx.is_array() || !jy.is_array() || jx.size() != jy.size() || jx.empty() || jx.size() > kMaxStars) {
    return "x and y: expected two arrays of the same length, 1.." + std::to_string(kMaxStars) + " numbers";
  }
  for (size_t i = 0; i < jx.size(); ++i) {
    if (!jx[i].is_number() || !jy[i].is_number()) return "x and y: entry " + std::to_string(i) + " is not a number";
    const double xi = jx[i].get<double>(), yi = jy[i].get<double>();
    if (!std::isfinite(xi) || !std::isfinite(yi)) return "x and y: entry " + std::to_string(i) + " is not finite";
    x->push_back(xi);
    y->push_back(yi);
  }
  return "";
}

// The named catalogue stars among a solve's identifications (its .corr table's index_id, a
// catalogue index: 0 = brightest), brightest first, at most 50; then the names of the deep-sky
// objects that reach into the field of `wcs` (job_products.h DeepSkyInField, brightest first,
// at most 50 objects).
std::vector<std::string> ObjectsInField(const fs::path& corr_path, const Catalog& catalog, const WcsSolution& wcs,
                                        const std::vector<DeepSkyObject>& deep_sky) {
  std::set<uint32_t> indices;
  for (double id : ReadFitsColumn(corr_path, 2, "index_id", 1000000)) {
    if (id >= 0 && id < static_cast<double>(catalog.size())) indices.insert(static_cast<uint32_t>(id));
  }
  std::vector<std::string> names;
  for (uint32_t index : indices) {
    const Star star = catalog[index];
    if (!star.name.empty()) names.push_back(star.name);
    if (names.size() >= 50) break;
  }
  if (!deep_sky.empty()) {
    for (const AnnotationPlan::DeepSky& d : DeepSkyInField(JobField(wcs), deep_sky, 50)) {
      for (const std::string& n : d.names) names.push_back(n);
    }
  }
  return names;
}

const char* NovaStatus(JobStatus s) { return s == JobStatus::kQueued ? "processing" : JobStatusName(s); }

std::string TimeOrNone(const std::string& t) { return t.empty() ? "None" : t; }

}  // namespace

struct NovaServer::Impl {
  ServeOptions options;
  JobStore store;
  Catalog catalog;
  // The installed deeper catalogues (Debian's Tycho-2 index files) for narrow fields, listed
  // once at start: installing one takes a restart.
  std::vector<fs::path> deeper_catalogs;
  // KStars' deep-sky objects (catalog/deep_sky.h), read once at start: the annotations' and
  // objects_in_field's NGC/IC/Messier objects (none when kstars-data's OpenNGC.kscat is absent).
  std::vector<DeepSkyObject> deep_sky;
  httplib::Server http;
  int port = 0;
  size_t jobs_on_disk = 0, resumed = 0;

  std::mutex queue_mutex;
  std::condition_variable queue_cv;
  std::deque<int> queue;
  int solving = 0;  // jobs taken off the queue and not finished (queue_mutex)
  bool stopping = false;
  std::vector<std::thread> workers;

  // Sessions survive a restart (DATA/sessions.json), so a client logged in before keeps
  // uploading, until the session expires.
  SessionStore sessions;

  explicit Impl(const ServeOptions& o)
      : options(o),
        store(o.data_dir.empty() ? DefaultServeDataDir() : o.data_dir),
        catalog(LoadDefaultCatalog()),
        deeper_catalogs(InstalledDeeperCatalogs()),
        deep_sky(LoadDefaultDeepSkyCatalog()),
        sessions(store.data_dir() / "sessions.json", static_cast<int64_t>(o.session_lifetime_days * 86400),
                 static_cast<size_t>(o.max_sessions)) {}

  // "" when the request names a live session, else the reason to refuse it.
  std::string SessionError(const json& request) {
    if (!request.contains("session") || !request["session"].is_string()) {
      return "no session with that key: log in first (/api/login)";
    }
    switch (sessions.Use(request["session"].get<std::string>())) {
      case SessionState::kValid: return "";
      case SessionState::kExpired:
        return "session expired (unused for more than " + FormatDays(options.session_lifetime_days) +
               " days): log in again (/api/login)";
      case SessionState::kUnknown: break;
    }
    return "no session with that key: log in first (/api/login)";
  }

  static std::string FormatDays(double days) {
    char text[32];
    std::snprintf(text, sizeof text, "%g", days);
    return text;
  }

  // "" when another job may be queued, else why not (max_queued_jobs).
  std::string BusyError() {
    std::lock_guard<std::mutex> lock(queue_mutex);
    const size_t in_flight = queue.size() + static_cast<size_t>(solving);
    if (in_flight < static_cast<size_t>(options.max_queued_jobs)) return "";
    return "server busy: " + std::to_string(in_flight) + " jobs queued or solving (--max-queued " +
           std::to_string(options.max_queued_jobs) + "); try again later";
  }

  void Enqueue(int id) {
    {
      std::lock_guard<std::mutex> lock(queue_mutex);
      queue.push_back(id);
    }
    queue_cv.notify_one();
  }

  void WorkerLoop() {
    try {
      DefaultIndexForThread(catalog);  // the pattern index, opened once for this worker
    } catch (const std::exception&) {
      // The first solve reports it in its job's log.
    }
    while (true) {
      int id = 0;
      {
        std::unique_lock<std::mutex> lock(queue_mutex);
        queue_cv.wait(lock, [this] { return stopping || !queue.empty(); });
        if (stopping) return;
        id = queue.front();
        queue.pop_front();
        ++solving;
      }
      RunJob(id);
      std::lock_guard<std::mutex> lock(queue_mutex);
      --solving;
    }
  }

  void RunJob(int id) {
    std::optional<JobRecord> found = store.Get(id);
    if (!found) return;
    JobRecord job = *found;
    job.status = JobStatus::kSolving;
    job.started_utc = NowUtcText();
    store.Save(job);
    try {
      // The default catalogue, and for a narrow field the installed deeper ones (Debian's
      // Tycho-2 index files), as the solve-field drop-in itself takes them.
      const SolveFieldRun run = RunSolveField(ArgsForJob(store, job), &catalog, deeper_catalogs);
      job.log = run.lines;
      const fs::path wcs = store.OutputPath(id, "wcs.fits");
      std::error_code ec;
      if (run.solved == 1 && fs::exists(wcs, ec)) {
        // wcs.fits read once, for the calibration and the objects in the field.
        const WcsSolution solved = ReadWcsFile(wcs);
        job.calibration = CalibrationJson(solved, wcs);
        job.objects_in_field =
            ObjectsInField(store.OutputPath(id, "corr.fits"), run.catalog_used ? *run.catalog_used : catalog, solved,
                           deep_sky);
        job.status = JobStatus::kSuccess;
      } else {
        job.status = JobStatus::kFailure;
        job.error_message = "not solved";
        for (const std::string& line : run.lines) {
          if (line.rfind("ERROR: ", 0) == 0) job.error_message = line.substr(7);
        }
      }
    } catch (const std::exception& e) {
      job.status = JobStatus::kFailure;
      job.error_message = e.what();
    }
    job.finished_utc = NowUtcText();
    store.Save(job);
  }

  // The products made on request (job_products.h), once per job: a per-job lock, so a second
  // request for a product being made waits for it instead of making it again.
  std::mutex product_locks_mutex;
  std::map<int, std::shared_ptr<std::mutex>> product_locks;
  std::once_flag constellations_once;
  ConstellationLines constellations;

  const ConstellationLines& Constellations() {
    std::call_once(constellations_once,
                   [this] { constellations = LoadConstellationLines(catalog); });
    return constellations;
  }

  std::shared_ptr<std::mutex> ProductLock(int id) {
    std::lock_guard<std::mutex> lock(product_locks_mutex);
    std::shared_ptr<std::mutex>& m = product_locks[id];
    if (!m) m = std::make_shared<std::mutex>();
    return m;
  }

  // The path of a solved job's output `name`, made now from the upload and wcs.fits when it is
  // new.fits or annotated.png and not there yet; nullopt when the job has no such file (not
  // solved, or a star list, which has no image).
  std::optional<fs::path> Product(const JobRecord& job, const std::string& name) {
    if (job.status != JobStatus::kSuccess) return std::nullopt;
    const fs::path path = store.OutputPath(job.id, name.c_str());
    std::error_code ec;
    const bool made_on_request = name == "new.fits" || name == "annotated.png";
    if (!made_on_request || fs::exists(path, ec))
      return fs::exists(path, ec) ? std::optional<fs::path>(path) : std::nullopt;
    if (job.kind == UploadKindName(UploadKind::kStarList)) return std::nullopt;
    const std::shared_ptr<std::mutex> lock = ProductLock(job.id);
    std::lock_guard<std::mutex> guard(*lock);
    if (fs::exists(path, ec)) return path;  // made while this request waited
    const WcsSolution wcs = ReadWcsFile(store.OutputPath(job.id, "wcs.fits"));
    if (name == "new.fits") {
      WriteNewFits(store.UploadPath(job.id), job.kind, wcs, path);
    } else {
      const AnnotationPlan plan =
          PlanAnnotations(wcs, catalog, Constellations(), store.OutputPath(job.id, "corr.fits"), {}, deep_sky);
      WriteAnnotatedDisplay(store.UploadPath(job.id), plan, path);
    }
    return path;
  }

  void Routes();
  void UrlUpload(const httplib::Request& req, httplib::Response& res, const httplib::ContentReader& reader);
  void Upload(const httplib::Request& req, httplib::Response& res, const httplib::ContentReader& reader);
};

void NovaServer::Impl::UrlUpload(const httplib::Request& req, httplib::Response& res,
                                  const httplib::ContentReader& reader) {
  std::string error;
  bool too_big = false;
  std::optional<json> j =
      RequestJsonFromBody(req, reader, static_cast<size_t>(options.max_upload_bytes), &too_big, &error);
  if (!j) return Reply(res, ErrorJson(error), too_big ? 413 : 200);
  if (const std::string why = SessionError(*j); !why.empty()) return Reply(res, ErrorJson(why));
  if (const std::string why = BusyError(); !why.empty()) return Reply(res, ErrorJson(why), 503);
  if (!j->contains("x") || !j->contains("y")) {
    return Reply(res, ErrorJson("url_upload of a URL is not offered: skyreg serve never fetches a URL; upload "
                                "the file (/api/upload) or send a star list (x, y, image_width, image_height)"));
  }
  std::vector<double> x, y;
  const std::string what = ReadCentroids(*j, &x, &y);
  if (!what.empty()) return Reply(res, ErrorJson(what));
  const auto w = NumberSetting(*j, "image_width"), h = NumberSetting(*j, "image_height");
  if (!w || !h || *w < 1 || *h < 1 || *w > 1e6 || *h > 1e6) {
    return Reply(res, ErrorJson("a star list needs image_width and image_height (1..1000000 px)"));
  }
  j->erase("session");
  j->erase("x");
  j->erase("y");
  JobRecord job;
  job.settings = *j;
  job.submitted_utc = NowUtcText();
  job.kind = UploadKindName(UploadKind::kStarList);
  job = store.Create(job, nullptr);
  WriteXyTable(store.UploadPath(job.id).string(), x, y);
  Enqueue(job.id);
  Reply(res, {{"status", "success"}, {"subid", job.id}, {"hash", ""}});
}

// /api/upload, read part by part as it arrives: request-json (at most 1 MB) in memory, the
// file part straight into an UploadSpool in the job store, counted against max_upload_bytes.
// Once a request is to be refused (too large, server busy, no session) its remaining bytes are
// read and dropped, so the client reads the answer instead of a reset connection; a body with a
// Content-Length over the limit is drained by cpp-httplib itself, unread.
void NovaServer::Impl::Upload(const httplib::Request& req, httplib::Response& res,
                              const httplib::ContentReader& reader) {
  constexpr size_t kMaxJsonBytes = 1 << 20;
  const std::string limit_error = "upload larger than the server's limit (--max-upload-mb " +
                                  FormatDays(static_cast<double>(options.max_upload_bytes) / 1e6) + ")";
  const std::string boundary = MultipartStream::BoundaryOf(req.get_header_value("Content-Type"));
  if (!req.is_multipart_form_data() || boundary.empty()) {
    reader([](const char*, size_t) { return true; });
    return Reply(res, ErrorJson("upload: expected a multipart/form-data body with the parts request-json and file"));
  }
  const std::string busy = BusyError();
  enum class Part { kOther, kJson, kFile } part = Part::kOther;
  std::string json_text, filename, refused;  // refused: why the file is not kept (decided early)
  bool json_found = false, file_found = false, too_big = false;
  std::optional<json> request;
  std::unique_ptr<UploadSpool> spool;
  MultipartStream body(
      boundary,
      [&](const MultipartStream::PartHeader& p) {
        part = Part::kOther;
        if (p.name == "request-json" && !json_found) {
          part = Part::kJson;
          json_found = true;
        } else if (p.name == "file" && !file_found) {
          part = Part::kFile;
          file_found = true;
          filename = p.filename;
          if (json_found && !too_big) {  // nova's clients send request-json first: check it now
            request = ParseRequestJson(json_text, &refused);
            if (request) refused = SessionError(*request);
          }
          if (refused.empty() && busy.empty()) {
            try {
              spool = std::make_unique<UploadSpool>(store.IncomingDir());
            } catch (const std::exception& e) {
              refused = std::string("server error: ") + e.what();
            }
          }
        }
      },
      [&](const char* data, size_t n) {
        if (part == Part::kJson) {
          too_big = too_big || json_text.size() + n > kMaxJsonBytes;
          if (!too_big) json_text.append(data, n);
        } else if (part == Part::kFile && spool) {
          if (spool->bytes() + static_cast<int64_t>(n) > options.max_upload_bytes) {
            too_big = true;
            spool.reset();  // the file is removed; the rest is dropped as it comes
          } else {
            spool->Write(data, n);  // a failed write is reported by Finish()
          }
        }
      });
  // The body goes to MultipartStream (multipart_stream.h: cpp-httplib's own multipart parser
  // cost more than receiving and storing the bytes). cpp-httplib picks its parser when `reader`
  // runs, from the request's Content-Type, so the request is relabelled first: the handler's
  // own Request object, which cpp-httplib passes as const but does not read again.
  {
    httplib::Headers& headers = const_cast<httplib::Request&>(req).headers;
    headers.erase("Content-Type");
    headers.emplace("Content-Type", "application/octet-stream");
  }
  bool malformed = false;
  bool read_all = reader([&](const char* data, size_t n) {
    if (!malformed && !body.Feed(data, n)) malformed = true;  // the rest is read and dropped
    return true;
  });
  if (read_all && (malformed || !body.finished())) read_all = false;
  if (!read_all) {
    const std::string length = req.get_header_value("Content-Length");
    if (!length.empty() && std::strtoull(length.c_str(), nullptr, 10) > static_cast<uint64_t>(options.max_upload_bytes) + (1u << 20)) {
      return Reply(res, ErrorJson(limit_error), 413);
    }
    return Reply(res, ErrorJson("upload: the body was cut off or is not a well-formed multipart form"), 400);
  }
  if (too_big) return Reply(res, ErrorJson(limit_error), 413);
  if (!busy.empty()) return Reply(res, ErrorJson(busy), 503);
  if (!refused.empty()) return Reply(res, ErrorJson(refused));
  std::string error;
  if (!request) {
    if (!json_found) return Reply(res, ErrorJson("no json: the form field 'request-json' is missing"));
    request = ParseRequestJson(json_text, &error);
    if (!request) return Reply(res, ErrorJson(error));
    if (const std::string why = SessionError(*request); !why.empty()) return Reply(res, ErrorJson(why));
  }
  if (!file_found || !spool) return Reply(res, ErrorJson("no file: the multipart part 'file' is missing"));
  if (!spool->Finish()) return Reply(res, ErrorJson("server error: " + spool->write_error()), 500);
  request->erase("session");
  JobRecord job;
  job.original_filename = CleanFilename(filename);
  job.settings = *request;
  job.submitted_utc = NowUtcText();
  const UploadKind kind = SniffUpload(spool->head());
  job.kind = UploadKindName(kind);
  if (kind == UploadKind::kUnknown) {
    // Not stored: a failed job that says why, so nova's clients see a "failure" status.
    job.status = JobStatus::kFailure;
    job.started_utc = job.finished_utc = job.submitted_utc;
    job.error_message = "the upload is not an image (FITS, JPEG, PNG, TIFF) or an .xyls/.axy star list";
    job = store.Create(job, nullptr);
  } else {
    job = store.Create(job, spool.get());
    Enqueue(job.id);
  }
  char hash[17];
  std::snprintf(hash, sizeof hash, "%016llx", static_cast<unsigned long long>(spool->hash()));
  Reply(res, {{"status", "success"}, {"subid", job.id}, {"hash", hash}});
}

void NovaServer::Impl::Routes() {
  auto guarded = [](auto handler) {
    return [handler](const httplib::Request& req, httplib::Response& res) {
      try {
        handler(req, res);
      } catch (const std::exception& e) {
        Reply(res, ErrorJson(std::string("server error: ") + e.what()), 500);
      }
    };
  };
  http.Get("/", [](const httplib::Request&, httplib::Response& res) {
    res.set_content(ServeWebPage(), "text/html; charset=utf-8");
  });
  http.Post("/api/login", guarded([this](const httplib::Request& req, httplib::Response& res) {
    std::string error;
    const std::optional<json> j = RequestJson(req, &error);
    if (!j) return Reply(res, ErrorJson(error));
    if (!j->contains("apikey") || !(*j)["apikey"].is_string()) return Reply(res, ErrorJson("need \"apikey\""));
    if (!options.api_key.empty() && (*j)["apikey"].get<std::string>() != options.api_key) {
      return Reply(res, ErrorJson("bad apikey"));
    }
    Reply(res, {{"status", "success"}, {"message", "authenticated user: skyreg"}, {"session", sessions.Create()}});
  }));
  http.Post("/api/upload", [this](const httplib::Request& req, httplib::Response& res,
                                   const httplib::ContentReader& reader) {
    try {
      Upload(req, res, reader);
    } catch (const std::exception& e) {
      Reply(res, ErrorJson(std::string("server error: ") + e.what()), 500);
    }
  });
  // url_upload: a URL is never fetched; a list of centroids (astroquery's
  // solve_from_source_list: "x", "y", "image_width", "image_height") becomes a star-list job.
  http.Post("/api/url_upload", [this](const httplib::Request& req, httplib::Response& res,
                                       const httplib::ContentReader& reader) {
    try {
      UrlUpload(req, res, reader);
    } catch (const std::exception& e) {
      Reply(res, ErrorJson(std::string("server error: ") + e.what()), 500);
    }
  });

  http.Get(R"(/api/submissions/(\d+)/?)", guarded([this](const httplib::Request& req, httplib::Response& res) {
    const std::optional<int> id = IdFromMatch(req);
    const std::optional<JobRecord> job = id ? store.Get(*id) : std::nullopt;
    if (!job) return Reply(res, ErrorJson("no such submission"), 404);
    json body = {{"user", 1},
                 {"processing_started", TimeOrNone(job->submitted_utc)},
                 {"processing_finished", TimeOrNone(job->finished_utc)},
                 {"user_images", {job->id}},
                 {"jobs", {job->id}},
                 {"job_calibrations", json::array()}};
    if (job->status == JobStatus::kSuccess) body["job_calibrations"].push_back({job->id, job->id});
    if (!job->error_message.empty()) body["error_message"] = job->error_message;
    Reply(res, body);
  }));
  auto with_job = [this, guarded](auto handler) {
    return guarded([this, handler](const httplib::Request& req, httplib::Response& res) {
      const std::optional<int> id = IdFromMatch(req);
      const std::optional<JobRecord> job = id ? store.Get(*id) : std::nullopt;
      if (!job) return Reply(res, ErrorJson("no such job"), 404);
      handler(*job, res);
    });
  };
  http.Get(R"(/api/jobs/(\d+)/?)", with_job([](const JobRecord& job, httplib::Response& res) {
    Reply(res, {{"status", NovaStatus(job.status)}});
  }));
  http.Get(R"(/api/jobs/(\d+)/info/?)", with_job([](const JobRecord& job, httplib::Response& res) {
    json body = {{"status", NovaStatus(job.status)},
                 {"original_filename", job.original_filename},
                 {"objects_in_field", job.objects_in_field},
                 {"machine_tags", json::array()},
                 {"tags", json::array()}};
    if (job.status == JobStatus::kSuccess) body["calibration"] = job.calibration;
    if (!job.error_message.empty()) body["error_message"] = job.error_message;
    Reply(res, body);
  }));
  http.Get(R"(/api/jobs/(\d+)/calibration/?)", with_job([](const JobRecord& job, httplib::Response& res) {
    if (job.status != JobStatus::kSuccess) {
      return Reply(res, {{"error", "no calibration data available for job " + std::to_string(job.id)}});
    }
    Reply(res, job.calibration);
  }));
  http.Get(R"(/api/jobs/(\d+)/(tags|machine_tags)/?)", with_job([](const JobRecord&, httplib::Response& res) {
    Reply(res, {{"tags", json::array()}});
  }));
  http.Get(R"(/api/jobs/(\d+)/objects_in_field/?)", with_job([](const JobRecord& job, httplib::Response& res) {
    Reply(res, {{"objects_in_field", job.objects_in_field}});
  }));
  // nova's annotations (job_products.h): the named stars and deep-sky objects in FITS pixels, and the grid drawn.
  http.Get(R"(/api/jobs/(\d+)/annotations/?)",
           with_job([this](const JobRecord& job, httplib::Response& res) {
             if (job.status != JobStatus::kSuccess)
               return Reply(res, {{"annotations", json::array()}});
             const WcsSolution wcs = ReadWcsFile(store.OutputPath(job.id, "wcs.fits"));
             Reply(res,
                   AnnotationsJson(PlanAnnotations(
                       wcs, catalog, Constellations(), store.OutputPath(job.id, "corr.fits"), {}, deep_sky)));
           }));
  // The solver's files, by fixed names inside the job's directory (new.fits and annotated.png
  // made on the first request).
  const std::pair<const char*, const char*> kFiles[] = {
      {R"(/wcs_file/(\d+)/?)", "wcs.fits"}, {R"(/new_fits_file/(\d+)/?)", "new.fits"},
      {R"(/corr_file/(\d+)/?)", "corr.fits"}, {R"(/rdls_file/(\d+)/?)", "rdls.fits"},
      {R"(/annotated_display/(\d+)/?)", "annotated.png"}};
  for (const auto& [route, name] : kFiles) {
    const char* file_name = name;
    http.Get(
        route, with_job([this, file_name](const JobRecord& job, httplib::Response& res) {
          const std::optional<fs::path> path = Product(job, file_name);
          if (!path) {
            return Reply(
                res,
                ErrorJson(std::string("job ") + std::to_string(job.id) + " has no " + file_name),
                404);
          }
          const bool png = fs::path(file_name).extension() == ".png";
          res.set_content(ReadFileToString(*path), png ? "image/png" : "application/fits");
          if (!png)
            res.set_header("Content-Disposition", std::string("attachment; filename=") + file_name);
        }));
  }
}

NovaServer::NovaServer(const ServeOptions& options) {
  options.Check();
  impl_ = std::make_unique<Impl>(options);
  Impl& s = *impl_;
  s.http.set_payload_max_length(static_cast<size_t>(options.max_upload_bytes) + (1 << 20));
  // cpp-httplib writes a reply's headers and body apart; with Nagle's algorithm the body waits
  // for the client's delayed ACK of the headers (40 ms on Linux), which every status poll paid.
  s.http.set_tcp_nodelay(true);
  const size_t http_threads = static_cast<size_t>(options.http_threads);
  s.http.new_task_queue = [http_threads] { return new httplib::ThreadPool(http_threads); };
  s.Routes();
  if (options.port == 0) {
    s.port = s.http.bind_to_any_port(options.bind);
    if (s.port <= 0) throw InputError("--bind " + options.bind + ": cannot bind any port");
  } else {
    if (!s.http.bind_to_port(options.bind, options.port)) {
      throw InputError("--port " + std::to_string(options.port) + ": cannot bind " + options.bind + ":" +
                       std::to_string(options.port) + " (in use, or not an address of this machine)");
    }
    s.port = options.port;
  }
  s.jobs_on_disk = s.store.size();
  for (int id : s.store.Resumable()) s.Enqueue(id);
  s.resumed = s.queue.size();
  const int n = options.jobs > 0 ? options.jobs : std::max(1u, std::thread::hardware_concurrency());
  for (int i = 0; i < n; ++i) s.workers.emplace_back([&s] { s.WorkerLoop(); });
}

NovaServer::~NovaServer() {
  Stop();
  for (std::thread& t : impl_->workers) t.join();
}

int NovaServer::port() const { return impl_->port; }
int NovaServer::workers() const { return static_cast<int>(impl_->workers.size()); }
size_t NovaServer::jobs_on_disk() const { return impl_->jobs_on_disk; }
size_t NovaServer::resumed() const { return impl_->resumed; }
const fs::path& NovaServer::data_dir() const { return impl_->store.data_dir(); }

void NovaServer::Run() { impl_->http.listen_after_bind(); }

void NovaServer::Stop() {
  {
    std::lock_guard<std::mutex> lock(impl_->queue_mutex);
    impl_->stopping = true;
  }
  impl_->queue_cv.notify_all();
  impl_->http.stop();
}

}  // namespace skyreg
