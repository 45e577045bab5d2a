#include "eval/bench/wcs_check.h"

#include <cmath>
#include <cstdlib>
#include <fstream>
#include <nlohmann/json.hpp>

#include "eval/bench/peer.h"
#include "skyreg/util/error.h"
#include "skyreg/util/json_read.h"
#include "skyreg/util/paths.h"
#include "skyreg/util/units.h"

#ifndef SKYREG_SOURCE_DIR
#define SKYREG_SOURCE_DIR "."
#endif

namespace skyreg::bench {

namespace fs = std::filesystem;

namespace {

// One script for every check: doc["mode"] says which. Pixels are 0-based (astropy origin 0),
// except in "compare", which is tools/real_images_blind.py's own function (1-based inside).
constexpr const char* kWcsScript = R"PY(
import json, sys, warnings
import numpy as np
from astropy.io import fits
from astropy.wcs import WCS, FITSFixedWarning
warnings.simplefilter('ignore', FITSFixedWarning)
doc = json.load(open(sys.argv[1]))
mode = doc['mode']
if mode == 'world2pix':
    out = {}
    for name, path in doc['wcs'].items():
        w = WCS(fits.getheader(path))
        ra = np.array(doc['ra_deg']); dec = np.array(doc['dec_deg'])
        # quiet: a WCS whose inverse diverges somewhere (a TAN-SIP far outside where it holds)
        # gives its last iterate there, which the comparison then counts as the error it is.
        x, y = w.all_world2pix(ra, dec, 0, quiet=True)
        # NaN (no pixel for that direction) goes out as null, which JSON can hold.
        fin = lambda a: [float(t) if np.isfinite(t) else None for t in a]
        out[name] = {'u': fin(x), 'v': fin(y)}
elif mode == 'pix2world':
    out = []
    for t in doc['tasks']:
        w = WCS(fits.getheader(t['wcs']))
        ra, dec = w.all_pix2world(np.array(t['u'], dtype=float), np.array(t['v'], dtype=float), 0)
        out.append({'ra_deg': np.atleast_1d(ra).tolist(), 'dec_deg': np.atleast_1d(dec).tolist()})
elif mode == 'pairs':
    out = []
    for t in doc['tasks']:
        wj = WCS(fits.getheader(t['wcs_j'])); wi = WCS(fits.getheader(t['wcs_i']))
        ra, dec = wj.all_pix2world(t['u'], t['v'], 0)
        u, v = wi.all_world2pix(ra, dec, 0)
        out.append({'u': u.tolist(), 'v': v.tolist()})
elif mode == 'compare':
    sys.path.insert(0, doc['tools_dir'])
    warnings.simplefilter('ignore')
    from real_images_blind import compare
    out = []
    for t in doc['tasks']:
        rms, mx, centre = compare(t['reference'], t['ours'], t['width'], t['height'])
        out.append({'rms_px': rms, 'max_px': mx, 'centre_rms_px': centre})
json.dump(out, open(sys.argv[2], 'w'))
)PY";

nlohmann::json RunWcsScript(const std::string& python, const fs::path& dir, const std::string& tag,
                            const nlohmann::json& doc) {
  const fs::path in = dir / (tag + ".json"), out = dir / ("mapped_" + tag + ".json"),
                 script = dir / "wcs_check.py";
  { std::ofstream(in) << doc.dump(); }
  { std::ofstream(script) << kWcsScript; }
  const std::string check = python + " " + ShellQuote(script.string()) + " " +
                            ShellQuote(in.string()) + " " + ShellQuote(out.string());
  SKYREG_REQUIRE(std::system(check.c_str()) == 0,
                 "the astropy WCS check failed (" << check << "); needs " << python
                                                  << " with numpy and astropy");
  return ParseJson(ReadFileToString(out), out.string());
}

}  // namespace

RaDec TruthSkyAt(const Intrinsics& k, const Eigen::Quaterniond& cam_from_enu,
                 const ObservedFrame& frame, const Eigen::Vector2d& uv) {
  const Eigen::Vector3d in_enu = cam_from_enu.conjugate() * k.CamFromImg(uv);
  const AzEl azel = AzElFromEnu(in_enu);
  return frame.ObservedToIcrs(azel.az_rad, azel.el_rad);
}

TruthGrid TruthGridOf(const Intrinsics& k, const Eigen::Quaterniond& cam_from_enu,
                      const ObservedFrame& frame, const TruthGridOptions& options) {
  const int nu = options.nu, nv = options.nv;
  SKYREG_REQUIRE(nu >= 2 && nv >= 2, "truth grid: at least 2 x 2 points (got " << nu << " x " << nv << ")");
  TruthGrid grid;
  for (int j = 0; j < nv; ++j) {
    for (int i = 0; i < nu; ++i) {
      const Eigen::Vector2d uv =
          options.cell_centres
              ? Eigen::Vector2d((i + 0.5) * k.width / nu - 0.5, (j + 0.5) * k.height / nv - 0.5)
              : Eigen::Vector2d((k.width - 1) * i / double(nu - 1), (k.height - 1) * j / double(nv - 1));
      if (options.min_elevation_deg) {
        if (!k.IsInImage(uv)) continue;
        const Eigen::Vector3d dir_in_enu = cam_from_enu.conjugate() * k.CamFromImg(uv);
        if (!dir_in_enu.allFinite() || AzElFromEnu(dir_in_enu).el_rad < *options.min_elevation_deg * kDegToRad) {
          continue;
        }
      }
      const RaDec radec = TruthSkyAt(k, cam_from_enu, frame, uv);
      grid.ra_deg.push_back(radec.ra_rad * kRadToDeg);
      grid.dec_deg.push_back(radec.dec_rad * kRadToDeg);
      grid.uv.push_back(uv);
    }
  }
  return grid;
}

RaDec ReportedRaDecOf(const nlohmann::json& truth, const ObservedFrame& frame) {
  const nlohmann::json& rep = truth.at("pointing_reported");
  return frame.ObservedToIcrs(rep.at("az_deg").get<double>() * kDegToRad,
                              rep.at("el_deg").get<double>() * kDegToRad);
}

std::map<std::string, std::vector<Eigen::Vector2d>> WorldToPixels(
    const std::string& python, const fs::path& dir, const std::map<std::string, fs::path>& wcs,
    const std::vector<double>& ra_deg, const std::vector<double>& dec_deg) {
  nlohmann::json doc{{"mode", "world2pix"}, {"ra_deg", ra_deg}, {"dec_deg", dec_deg},
                     {"wcs", nlohmann::json::object()}};
  for (const auto& [name, path] : wcs) doc["wcs"][name] = path.string();
  const nlohmann::json mapped = RunWcsScript(python, dir, "grid", doc);
  std::map<std::string, std::vector<Eigen::Vector2d>> out;
  for (const auto& [name, path] : wcs) {
    const nlohmann::json& m = mapped.at(name);
    std::vector<Eigen::Vector2d>& uv = out[name];
    for (size_t k = 0; k < m.at("u").size(); ++k) {
      const nlohmann::json& u = m.at("u")[k];
      const nlohmann::json& v = m.at("v")[k];
      uv.emplace_back(u.is_null() ? std::nan("") : u.get<double>(), v.is_null() ? std::nan("") : v.get<double>());
    }
  }
  return out;
}

std::vector<std::vector<RaDec>> PixelsToWorld(const std::string& python, const fs::path& dir,
                                              const std::vector<PixelTask>& tasks) {
  if (tasks.empty()) return {};
  nlohmann::json doc{{"mode", "pix2world"}, {"tasks", nlohmann::json::array()}};
  for (const PixelTask& t : tasks) {
    nlohmann::json task{{"wcs", t.wcs.string()}, {"u", nlohmann::json::array()}, {"v", nlohmann::json::array()}};
    for (const Eigen::Vector2d& uv : t.uv) {
      task["u"].push_back(uv.x());
      task["v"].push_back(uv.y());
    }
    doc["tasks"].push_back(task);
  }
  const nlohmann::json mapped = RunWcsScript(python, dir, "pix2world", doc);
  std::vector<std::vector<RaDec>> out;
  for (const nlohmann::json& m : mapped) {
    std::vector<RaDec> sky;
    for (size_t k = 0; k < m.at("ra_deg").size(); ++k) {
      sky.push_back({m.at("ra_deg")[k].get<double>() * kDegToRad, m.at("dec_deg")[k].get<double>() * kDegToRad});
    }
    out.push_back(std::move(sky));
  }
  return out;
}

std::vector<std::vector<Eigen::Vector2d>> MapThroughPairs(const std::string& python, const fs::path& dir,
                                                          const std::string& tag,
                                                          const std::vector<PairTask>& tasks) {
  nlohmann::json doc{{"mode", "pairs"}, {"tasks", nlohmann::json::array()}};
  for (const PairTask& t : tasks) {
    nlohmann::json task{{"wcs_i", t.wcs_i.string()}, {"wcs_j", t.wcs_j.string()},
                        {"u", nlohmann::json::array()}, {"v", nlohmann::json::array()}};
    for (const Eigen::Vector2d& uv : t.uv_j) {
      task["u"].push_back(uv.x());
      task["v"].push_back(uv.y());
    }
    doc["tasks"].push_back(task);
  }
  const nlohmann::json mapped = RunWcsScript(python, dir, "pairs_" + tag, doc);
  std::vector<std::vector<Eigen::Vector2d>> out;
  for (const nlohmann::json& m : mapped) {
    std::vector<Eigen::Vector2d> uv;
    for (size_t k = 0; k < m.at("u").size(); ++k) {
      uv.emplace_back(m.at("u")[k].get<double>(), m.at("v")[k].get<double>());
    }
    out.push_back(std::move(uv));
  }
  return out;
}

fs::path DefaultToolsDir() { return fs::path(SKYREG_SOURCE_DIR) / "tools"; }

std::vector<ReferenceComparison> CompareWithReference(const std::string& python, const fs::path& dir,
                                                      const fs::path& tools_dir,
                                                      const std::vector<ReferenceTask>& tasks) {
  if (tasks.empty()) return {};
  SKYREG_REQUIRE(fs::exists(tools_dir / "real_images_blind.py"),
                 "WCS comparison: " << (tools_dir / "real_images_blind.py").string()
                                    << " not found (the source tree's tools/)");
  nlohmann::json doc{{"mode", "compare"}, {"tools_dir", tools_dir.string()}, {"tasks", nlohmann::json::array()}};
  for (const ReferenceTask& t : tasks) {
    doc["tasks"].push_back({{"reference", t.reference.string()}, {"ours", t.ours.string()},
                            {"width", t.width}, {"height", t.height}});
  }
  const nlohmann::json mapped = RunWcsScript(python, dir, "compare", doc);
  std::vector<ReferenceComparison> out;
  for (const nlohmann::json& m : mapped) {
    out.push_back({m.at("rms_px").get<double>(), m.at("max_px").get<double>(),
                   m.at("centre_rms_px").get<double>()});
  }
  return out;
}

GridError GridErrorOf(const std::vector<Eigen::Vector2d>& mapped, const std::vector<Eigen::Vector2d>& expected) {
  SKYREG_CHECK(mapped.size() == expected.size(), "grid error: " << mapped.size() << " mapped points for "
                                                                << expected.size() << " expected");
  GridError e;
  double sum = 0;
  for (size_t k = 0; k < mapped.size(); ++k) {
    const double d = std::hypot(mapped[k].x() - expected[k].x(), mapped[k].y() - expected[k].y());
    sum += d * d;
    e.max_px = std::max(e.max_px, d);
  }
  e.rms_px = mapped.empty() ? 0 : std::sqrt(sum / mapped.size());
  return e;
}

}  // namespace skyreg::bench
