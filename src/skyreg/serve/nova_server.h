// skyreg/serve/nova_server.h: `skyreg serve`, a local service speaking nova.astrometry.net's API.
//
// Clients written for nova (astroquery's AstrometryNet, nova's client.py, scripts) work
// against it unchanged. HTTP by cpp-httplib, bodies by nlohmann json. Endpoints (nova's names
// and shapes; a trailing '/' is accepted on every GET):
//   POST /api/login         form field request-json={"apikey": K} -> {"status": "success",
//                           "message", "session"}; with --api-key only K is accepted
//   POST /api/upload        multipart: request-json (with "session" and nova's settings:
//                           scale_units/scale_type/scale_lower/scale_upper/scale_est/scale_err,
//                           image_width/image_height for star lists; others accepted and unused)
//                           and file (FITS/JPEG/PNG/TIFF image or .xyls/.axy star list, checked
//                           by content) -> {"status": "success", "subid", "hash"}
//   POST /api/url_upload    a star list (request-json "x", "y" in FITS's 1-based pixels,
//                           brightest first, "image_width", "image_height": astroquery's
//                           solve_from_source_list) becomes a job; a "url" is refused (the
//                           server never fetches a URL)
//   GET  /api/submissions/N {"user", "processing_started", "processing_finished",
//                           "user_images", "jobs", "job_calibrations": [[job, calibration]]}
//   GET  /api/jobs/N        {"status": "processing" (queued) | "solving" | "success" | "failure"}
//   GET  /api/jobs/N/info   status, original_filename, tags, machine_tags (empty),
//                           objects_in_field, and calibration when solved
//   GET  /api/jobs/N/calibration  {"ra", "dec", "radius", "pixscale", "orientation", "parity",
//                           "width_arcsec", "height_arcsec"} as nova computes them from the
//                           WCS (net/wcs.py TanWCS: centre = WCS at ((W+1)/2, (H+1)/2) in FITS
//                           pixels; pixscale = 3600 sqrt|det CD| arcsec/px; parity = +1 when
//                           det CD >= 0, else -1; orientation = -atan2(p CD21 - CD12,
//                           p CD11 + CD22) deg, "up is ... E of N"; radius = pixscale *
//                           hypot(W, H) / 2 in deg), through dropin/wcs_info.h
//   GET  /api/jobs/N/objects_in_field  the named catalogue stars the solve identified (the
//                           .corr's index_id), brightest first, at most 50
//   GET  /api/jobs/N/tags, /machine_tags  empty lists
//   GET  /api/jobs/N/annotations  the named stars the annotated display marks, in nova's
//                           shape (FITS pixels), and the grid and constellation lines drawn
//   GET  /wcs_file/N, /new_fits_file/N, /corr_file/N, /rdls_file/N  the solver's files
//   GET  /annotated_display/N  the annotated display of an image job (job_products.h: RA/Dec
//                           grid, constellation lines, matched and named stars)
//   GET  /                  the web page (web_page.h): drop an image, watch it solve
// Solving: uploads become jobs (job_store.h) on a queue served by `jobs` worker threads, each
// solving with dropin's solve-field flow (RunSolveField: blind, scale hints, WCS, .corr,
// .rdls) on the one catalogue loaded at start and the pattern index each worker opens once
// (solve/blind_source.h DefaultIndexForThread), so a solve costs the solve. A job says
// "success" as soon as its WCS exists; new.fits and annotated.png are made from the files on
// disk on their first request (job_products.h), once per job.
// Safety: binds to 127.0.0.1 unless told; another address needs an API key (Check());
// an upload is parsed as it arrives (multipart_stream.h) and written to the job store
// (job_store.h UploadSpool), never held
// whole in memory, and one over max_upload_bytes is refused (413) as soon as it is known (its
// Content-Length, else while reading; the rest is read and dropped so the client sees the
// answer); the type is decided by the content; paths are made of the data directory and
// server-made integers only. Bounded: at most http_threads requests are served at once (the
// rest wait in the kernel's listen queue), each holding a fixed-size buffer; at most
// max_queued_jobs jobs wait or run (an upload beyond is refused with 503); sessions expire
// (session_store.h) and at most max_sessions are kept.
// Failure: options that Check() refuses, or a port that cannot be bound, throw InputError;
// everything a client sends is answered (an "error" status, a "failure" job), never thrown.
#pragma once

#include <cstdint>
#include <filesystem>
#include <memory>
#include <string>

namespace skyreg {

struct ServeOptions {
  std::string bind = "127.0.0.1";
  int port = 8080;                 // 0: any free port (see NovaServer::port())
  std::string api_key;             // required when `bind` is not a loopback address
  std::filesystem::path data_dir;  // empty: DefaultServeDataDir()
  int jobs = 0;                    // solver workers; 0: the machine's cores
  int64_t max_upload_bytes = 200LL * 1024 * 1024;
  double session_lifetime_days = 7;  // a session unused this long is refused and forgotten
  int max_sessions = 10000;          // sessions.json's cap: the least recently used go first
  int max_queued_jobs = 1000;        // jobs waiting or solving; an upload beyond: 503
  int http_threads = 8;              // requests served at once

  void Check() const;  // throws InputError naming the option
};

// $XDG_DATA_HOME/skyreg/serve, else $HOME/.local/share/skyreg/serve.
std::filesystem::path DefaultServeDataDir();
// 127.0.0.0/8, ::1 and "localhost".
bool IsLoopbackAddress(const std::string& address);

class NovaServer {
 public:
  // Opens the job store, loads the catalogue, binds the port and starts the workers (queued
  // and interrupted jobs of an earlier run first).
  explicit NovaServer(const ServeOptions& options);
  ~NovaServer();  // Stop(), then waits for the workers (a running solve finishes)
  NovaServer(const NovaServer&) = delete;
  NovaServer& operator=(const NovaServer&) = delete;

  int port() const;           // the bound port
  int workers() const;
  size_t jobs_on_disk() const;  // at start
  size_t resumed() const;       // queued again at start
  const std::filesystem::path& data_dir() const;

  void Run();   // serves until Stop()
  void Stop();  // thread-safe

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace skyreg
