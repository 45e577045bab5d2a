// stellarsolver_harness: the real client. Debian's StellarSolver 2.4 (libstellarsolver, the
// library KStars/Ekos plate-solves with) solving an image through its external-program modes
// with the paths pointed at skyreg's drop-ins: SOLVER_ASTAP runs build/astap_cli and reads its
// .ini and .wcs; SOLVER_LOCALASTROMETRY runs build/solve-field and then build/wcsinfo on the
// .wcs; SOLVER_ONLINEASTROMETRY ("online", KStars' online astrometry.net mode) talks the nova
// API to the URL given instead of PROGRAM_DIR (skyreg serve): login, upload, the submission's
// job, its status, calibration and WCS file. StellarSolver builds the command lines and the
// requests itself (its ExternalExtractorSolver and OnlineSolver), so this tests skyreg against
// StellarSolver's own code, not a copy of its arguments.
//
// Usage: stellarsolver_harness astap|astrometry IMAGE.fits PROGRAM_DIR WORK_DIR
//            [SCALE_LO SCALE_HI (arcsec/px) [RA_DEG DEC_DEG]]
//        stellarsolver_harness online IMAGE.fits URL WORK_DIR [...]  (URL: http://HOST:PORT, the API below it)
// Prints one line of JSON: {"solved": true|false, "ra_deg", "dec_deg", "orientation_deg",
// "pixscale_arcsec", "field_width_arcmin", "field_height_arcmin", "parity", "has_wcs"}.
// Exit 0 when StellarSolver solved, 1 when it did not, 2 on bad usage or an unreadable image, 3
// when StellarSolver's online mode stalled (below; it prints {"solved": false, "stalled": true}).
//
// The stall: StellarSolver 2.4's OnlineSolver polls the job from a thread that wakes every 2 s,
// and when it wakes to find the calibration requested but not yet answered it stops listening
// for replies and ends; nothing then ends solve(), which waits forever (onlinesolver.cpp run()).
// A server whose calibration reply takes 3 s shows it every time (a delaying proxy in front of
// skyreg serve: the log ends at "Requesting the results..." / "Waiting for Stars and WCS");
// a loaded machine can make it happen once. The watchdog below ends the harness 20 s after
// that request (a healthy run finishes within a second of it, and a reply can no longer end
// the solve after at most 2 s + StellarSolver's own 10 s wait for the WCS).
#include <unistd.h>

#include <QCoreApplication>
#include <QDir>
#include <QElapsedTimer>
#include <QString>
#include <QTimer>
#include <algorithm>
#include <cstdio>
#include <exception>
#include <string>
#include <vector>

#include <fitsio.h>  // TFLOAT, the Statistic data type code
#include <libstellarsolver/stellarsolver.h>

#include "skyreg/image/image_io.h"

int main(int argc, char** argv) {
  QCoreApplication app(argc, argv);
  if (argc != 5 && argc != 7 && argc != 9) {
    std::fprintf(stderr, "usage: %s astap|astrometry|online IMAGE.fits PROGRAM_DIR|URL WORK_DIR [LO HI [RA DEC]]\n",
                 argv[0]);
    return 2;
  }
  const std::string mode = argv[1];
  if (mode != "astap" && mode != "astrometry" && mode != "online") {
    std::fprintf(stderr, "mode must be astap, astrometry or online, got %s\n", mode.c_str());
    return 2;
  }
  skyreg::Image image;
  try {
    image = skyreg::ReadImage(argv[2]);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s\n", e.what());
    return 2;
  }
  // The buffer StellarSolver takes: 32-bit float, one channel, row 0 first (FITS order).
  std::vector<float> pixels(image.pixels.begin(), image.pixels.end());
  FITSImage::Statistic stats;
  stats.dataType = TFLOAT;
  stats.bytesPerPixel = 4;
  stats.ndim = 2;
  stats.width = static_cast<uint16_t>(image.width);
  stats.height = static_cast<uint16_t>(image.height);
  stats.channels = 1;
  stats.samples_per_channel = static_cast<uint32_t>(image.width * image.height);
  stats.size = static_cast<int64_t>(pixels.size() * sizeof(float));
  float lo = pixels.empty() ? 0 : pixels[0], hi = lo;
  double sum = 0;
  for (float p : pixels) {
    lo = std::min(lo, p);
    hi = std::max(hi, p);
    sum += p;
  }
  stats.min[0] = lo;
  stats.max[0] = hi;
  stats.mean[0] = pixels.empty() ? 0 : sum / pixels.size();

  StellarSolver solver(SSolver::SOLVE, stats, reinterpret_cast<const uint8_t*>(pixels.data()));
  const QString programs = QString::fromStdString(argv[3]);
  const QString work = QString::fromStdString(argv[4]);
  QDir().mkpath(work);
  ExternalProgramPaths paths = StellarSolver::getDefaultExternalPaths(LINUX_DEFAULT);
  paths.astapBinaryPath = programs + "/astap_cli";
  paths.solverPath = programs + "/solve-field";
  paths.wcsPath = programs + "/wcsinfo";
  paths.confPath = work + "/astrometry.cfg";
  solver.setExternalFilePaths(paths);
  solver.setProperty("BasePath", work);
  solver.setProperty("ProcessType", SSolver::SOLVE);
  solver.setProperty("ExtractorType", SSolver::EXTRACTOR_BUILTIN);
  solver.setProperty("SolverType", mode == "astap"       ? SSolver::SOLVER_ASTAP
                                   : mode == "online" ? SSolver::SOLVER_ONLINEASTROMETRY
                                                      : SSolver::SOLVER_LOCALASTROMETRY);
  if (mode == "online") {
    solver.setProperty("AstrometryAPIURL", programs);
    solver.setProperty("AstrometryAPIKey", QString("skyreg-harness"));
  }
  solver.setProperty("FileToProcess", QString::fromStdString(argv[2]));
  solver.setProperty("AutoGenerateAstroConfig", true);
  solver.setParameters(StellarSolver::getBuiltInProfiles()[SSolver::Parameters::DEFAULT]);
  if (argc >= 7) {
    solver.setSearchScale(std::stod(argv[5]), std::stod(argv[6]), SSolver::ARCSEC_PER_PIX);
    solver.setProperty("UseScale", true);
  }
  if (argc == 9) {
    solver.setSearchPositionInDegrees(std::stod(argv[7]), std::stod(argv[8]));
    solver.setProperty("UsePosition", true);
  }
  QElapsedTimer since_results_requested;  // started at "Requesting the results..." (online mode)
  QObject::connect(&solver, &StellarSolver::logOutput, [&](const QString& text) {
    std::fprintf(stderr, "stellarsolver: %s\n", text.toUtf8().constData());
    if (text.startsWith("Requesting the results")) since_results_requested.start();
  });
  QTimer watchdog;
  QObject::connect(&watchdog, &QTimer::timeout, [&] {
    if (!since_results_requested.isValid() || since_results_requested.elapsed() < 20000) return;
    std::fprintf(stderr, "harness: StellarSolver's online mode stalled: no end of solve() 20 s after it requested "
                         "the calibration (its monitoring thread stopped listening)\n");
    std::printf("{\"solved\": false, \"stalled\": true}\n");
    std::fflush(stdout);
    std::fflush(stderr);
    ::_exit(3);  // solve() never returns by itself; nothing else to clean up in a test harness
  });
  if (mode == "online") watchdog.start(500);
  const bool solved = solver.solve() && solver.solvingDone() && !solver.failed();
  const FITSImage::Solution& s = solver.getSolution();
  if (solved) {
    std::printf("{\"solved\": true, \"ra_deg\": %.9f, \"dec_deg\": %.9f, \"orientation_deg\": %.6f, "
                "\"pixscale_arcsec\": %.9f, \"field_width_arcmin\": %.6f, \"field_height_arcmin\": %.6f, "
                "\"parity\": \"%s\", \"has_wcs\": %s}\n",
                s.ra, s.dec, s.orientation, s.pixscale, s.fieldWidth, s.fieldHeight,
                FITSImage::getShortParityText(s.parity).toUtf8().constData(), solver.hasWCSData() ? "true" : "false");
  } else {
    std::printf("{\"solved\": false}\n");
  }
  return solved ? 0 : 1;
}
