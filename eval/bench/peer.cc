#include "eval/bench/peer.h"

#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <fstream>
#include <iomanip>
#include <sstream>

#include "skyreg/util/error.h"
#include "skyreg/util/json_read.h"
#include "skyreg/util/paths.h"
#include "skyreg/util/timer.h"
#include "skyreg/util/units.h"

namespace skyreg::bench {

namespace fs = std::filesystem;

namespace {
double ChildrenCpuMs() {
  rusage usage{};
  getrusage(RUSAGE_CHILDREN, &usage);
  return (usage.ru_utime.tv_sec + usage.ru_stime.tv_sec) * 1e3 +
         (usage.ru_utime.tv_usec + usage.ru_stime.tv_usec) * 1e-3;
}
}  // namespace

double RunTimedMs(const std::string& shell_command, int& status, double* cpu_ms) {
  const double cpu0 = ChildrenCpuMs();
  const Stopwatch watch;
  const int raw = std::system(shell_command.c_str());
  const double ms = watch.ElapsedMs();
  if (cpu_ms) *cpu_ms = ChildrenCpuMs() - cpu0;
  status = raw == -1 ? -1 : (WIFEXITED(raw) ? WEXITSTATUS(raw) : 128 + WTERMSIG(raw));
  return ms;
}

std::string LoadAverageText() {
  std::ifstream in("/proc/loadavg");
  double a = 0, b = 0, c = 0;
  in >> a >> b >> c;
  std::ostringstream s;
  s << std::fixed << std::setprecision(2) << a << " " << b << " " << c;
  return s.str();
}

std::string ShellQuote(const std::string& s) {
  bool safe = !s.empty();
  for (char c : s) {
    if (!(std::isalnum(static_cast<unsigned char>(c)) || std::string_view("/._-+:,=@%").find(c) != std::string_view::npos)) {
      safe = false;
    }
  }
  if (safe) return s;
  std::string out = "'";
  for (char c : s) {
    if (c == '\'') {
      out += "'\\''";
    } else {
      out += c;
    }
  }
  return out + "'";
}

fs::path SelfExecutable() {
  char self[4096];
  const ssize_t n = readlink("/proc/self/exe", self, sizeof(self) - 1);
  SKYREG_CHECK(n > 0, "cannot find the running executable (/proc/self/exe)");
  self[n] = '\0';
  // The benchmarks run in skyreg-eval, built next to skyreg (eval/cli/CMakeLists.txt).
  return fs::path(self).parent_path() / "skyreg";
}

bool HaveSolveField() {
  if (std::system("command -v solve-field > /dev/null 2>&1") != 0) return false;
  std::error_code ec;
  for (const fs::directory_entry& e : fs::directory_iterator("/usr/share/astrometry", ec)) {
    const std::string name = e.path().filename().string();
    if (name.rfind("index-", 0) == 0 && e.path().extension() == ".fits") return true;
  }
  return false;
}

std::string SolveFieldInstallHint() {
  return "astrometry.net's solve-field or its index files are not installed; install them with "
         "`sudo tools/install_deps.sh --peers` (Debian: apt-get install astrometry.net "
         "astrometry-data-tycho2), or run with --skip-peer";
}

void SolveFieldOptions::Check() const {
  SKYREG_REQUIRE(scale_low_arcsec >= 0 && scale_high_arcsec >= scale_low_arcsec,
                 "solve-field options: scale range [" << scale_low_arcsec << ", "
                                                      << scale_high_arcsec << "] arcsec/px invalid");
  SKYREG_REQUIRE(radius_deg >= 0 && downsample >= 0 && cpulimit_s >= 0 && timeout_s >= 0,
                 "solve-field options: radius, downsample, cpulimit and timeout must be >= 0");
  SKYREG_REQUIRE(tweak_order >= 0 && tweak_order <= 10,
                 "solve-field options: tweak order must be in [0, 10], got " << tweak_order);
}

PeerRun RunSolveField(const fs::path& image, const fs::path& wcs_out, const fs::path& dir,
                      const SolveFieldOptions& options) {
  options.Check();
  PeerRun run;
  run.log = dir / (image.stem().string() + ".solve-field.log");
  std::ostringstream cmd;
  cmd << std::setprecision(8);
  if (options.timeout_s > 0) cmd << "timeout -k 5 " << options.timeout_s << " ";
  cmd << "solve-field --overwrite --no-plots --dir " << ShellQuote(dir.string()) << " --out "
      << ShellQuote(image.stem().string() + ".astrometry");
  if (options.scale_high_arcsec > 0) {
    cmd << " --scale-units arcsecperpix --scale-low " << options.scale_low_arcsec
        << " --scale-high " << options.scale_high_arcsec;
  }
  if (options.position) {
    cmd << " --ra " << options.position->ra_rad * kRadToDeg << " --dec "
        << options.position->dec_rad * kRadToDeg << " --radius " << options.radius_deg;
  }
  if (options.downsample > 0) cmd << " --downsample " << options.downsample;
  if (options.cpulimit_s > 0) cmd << " --cpulimit " << options.cpulimit_s;
  if (options.fast_extraction) cmd << " --no-remove-lines --uniformize 0";
  if (options.tweak_order > 0) cmd << " --tweak-order " << options.tweak_order;
  cmd << " --new-fits none --rdls none --corr none --match none --index-xyls none --wcs "
      << ShellQuote(wcs_out.string()) << " " << ShellQuote(image.string()) << " > "
      << ShellQuote(run.log.string()) << " 2>&1";
  run.command = cmd.str();
  fs::remove(wcs_out);
  run.ms = RunTimedMs(run.command, run.status, &run.cpu_ms);
  // coreutils timeout exits 124 on the limit (137 when it had to KILL).
  run.timed_out = options.timeout_s > 0 && (run.status == 124 || run.status == 137);
  run.solved = run.status == 0 && fs::exists(wcs_out);
  if (run.solved) run.wcs = wcs_out;
  return run;
}

namespace {

// SEP on the frame: prints nothing, writes timings and positions as JSON.
constexpr const char* kSepScript = R"PY(
import json, sys, time
import numpy as np
from astropy.io import fits
import sep
path, sigma, thresh, reps, out = sys.argv[1], float(sys.argv[2]), float(sys.argv[3]), int(sys.argv[4]), sys.argv[5]
data = np.ascontiguousarray(fits.getdata(path).astype(np.float32))
sep.set_extract_pixstack(50000000)
sep.set_sub_object_limit(8192)
r = int(np.ceil(3 * sigma))
yy, xx = np.mgrid[-r:r + 1, -r:r + 1]
kernel = np.exp(-(xx * xx + yy * yy) / (2 * sigma * sigma)).astype(np.float32)
best_extract = best_winpos = 1e30
for _ in range(reps):
    t0 = time.perf_counter()
    bkg = sep.Background(data, bw=64, bh=64, fw=3, fh=3)
    sub = data - bkg.back()
    rms = bkg.rms()
    objs = sep.extract(sub, thresh, err=rms, minarea=5, filter_kernel=kernel, filter_type='matched')
    t1 = time.perf_counter()
    xw, yw, flag = sep.winpos(sub, objs['x'], objs['y'], sigma)
    t2 = time.perf_counter()
    best_extract = min(best_extract, t1 - t0)
    best_winpos = min(best_winpos, t2 - t1)
json.dump({'extract_ms': best_extract * 1e3, 'winpos_ms': best_winpos * 1e3,
           'sep_version': sep.__version__,
           'x': xw.tolist(), 'y': yw.tolist(), 'x_iso': objs['x'].tolist(), 'y_iso': objs['y'].tolist()},
          open(out, 'w'))
)PY";

}  // namespace

nlohmann::json RunSep(const std::string& python, const fs::path& dir, const fs::path& frame,
                      double psf_sigma_px, double threshold_sigma, int reps) {
  const fs::path script = dir / "sep_bench.py";
  const fs::path sep_json = dir / "sep.json";
  { std::ofstream(script) << kSepScript; }
  const std::string command = python + " " + script.string() + " " + frame.string() + " " +
                              std::to_string(psf_sigma_px) + " " + std::to_string(threshold_sigma) +
                              " " + std::to_string(reps) + " " + sep_json.string();
  const int status = std::system(command.c_str());
  SKYREG_REQUIRE(status == 0, "SEP run failed (" << command << "); needs " << python
                                                 << " with numpy, astropy and sep");
  return ParseJson(ReadFileToString(sep_json), sep_json.string());
}

}  // namespace skyreg::bench
