// eval/experiment/paper_headline.cc: the paper study's headline table (paper_parts.h).
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <sstream>

#include "eval/experiment/paper_parts.h"

namespace skyreg::experiment::paper {
namespace {

std::string Pct(double x) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.2f %%", 100 * x);
  return buf;
}
std::string Num(double x, const char* unit, int digits = 3) {
  char buf[48];
  if (x != 0 && std::abs(x) < std::pow(10.0, -digits)) {
    std::snprintf(buf, sizeof buf, "%.1e%s", x, unit);  // too small for the fixed digits
  } else {
    std::snprintf(buf, sizeof buf, "%.*f%s", digits, x, unit);
  }
  return buf;
}

}  // namespace

json Headline(const json& out) {
  json rows = json::array();
  auto row = [&](const std::string& figure, const std::string& quantity, const std::string& paper,
                 const std::string& skyreg, const std::string& mode, bool pass) {
    rows.push_back({{"figure", figure}, {"quantity", quantity}, {"paper", paper}, {"skyreg", skyreg},
                    {"mode", mode}, {"agrees", pass}});
  };
  if (out.contains("fig5")) {
    const json& f = out["fig5"];
    row("Fig. 5", "double star flagged as outlier", "yes", f["double_flagged"].get<bool>() ? "yes" : "no", "render",
        f["double_flagged"].get<bool>());
    row("Fig. 5", "other stars moved by removing it", "unchanged",
        "max " + Num(f["others_moved_max_px"].get<double>(), " px", 4) + ", RMS " +
            Num(f["others_moved_rms_px"].get<double>(), " px", 4),
        "render", f["others_moved_max_px"].get<double>() < 0.05);
  }
  if (out.contains("fig6")) {
    for (const json& r : out["fig6"]["readings"]) {
      const json& sum = r["summary"];
      const int frames = sum["frames"].get<int>();
      row("Fig. 6 " + r["name"].get<std::string>(), "re-projection error (every star of every frame)", "< 1 px",
          "worst star " + Num(r["reprojection_star_max_px"].get<double>(), " px") + "; median frame RMS " +
              Num(r["reprojection_rms_median_px"].get<double>(), " px") + "; " +
              std::to_string(r["frames_all_stars_under_1px"].get<int>()) + "/" + std::to_string(frames) +
              " frames all < 1 px",
          "render", r["reprojection_star_max_px"].get<double>() < 1.0);
      row("Fig. 6 " + r["name"].get<std::string>(), "star identification rate", "> 97.4 % (section 4)",
          Pct(sum["star_identification_rate"].get<double>()) + ", false " +
              Pct(sum["false_identification_fraction"].get<double>()) + ", frames " +
              Pct(sum["frame_identification_rate"].get<double>()),
          "render", sum["star_identification_rate"].get<double>() > 0.974);
    }
  }
  if (out.contains("fig7")) {
    for (const json& c : out["fig7"]["conditions"]) {
      row("Fig. 7", "star identification, worst focal step (" + c["name"].get<std::string>() + ")", "> 97.4 %",
          Pct(c["min_star_identification_rate"].get<double>()) + ", false <= " +
              Pct(c["max_false_identification_fraction"].get<double>()),
          "render, pooled", c["min_star_identification_rate"].get<double>() > 0.974);
      row("Fig. 7", "quadrilateral identification, worst step (" + c["name"].get<std::string>() + ")", "100 %",
          Pct(c["min_quad_identification_rate"].get<double>()), "render, pooled",
          c["min_quad_identification_rate"].get<double>() >= 1.0);
    }
  }
  if (out.contains("fig8")) {
    const json& f = out["fig8"];
    double worst = 0, worst_exact = 0, rot = 0, rot_image = 0;
    for (const json& p : f["pairs"]) {
      worst = std::max(worst, p["max_px"].get<double>());
      rot = std::max(rot, p["rotation_error_arcsec"].get<double>());
      rot_image = std::max(rot_image, p["image_rotation_error_arcsec"].get<double>());
    }
    for (const json& p : f["exact"]["pairs"]) worst_exact = std::max(worst_exact, p["max_px"].get<double>());
    row("Fig. 8", "inter-camera re-projection error, worst star of 3 pairs", "< 1 px", Num(worst, " px"), "render",
        worst < 1.0);
    row("Fig. 8", "the same without atmospheric and centroid error", "< 0.25 px", Num(worst_exact, " px", 4),
        "star list (exact centroids)", worst_exact < 0.25);
    row("Fig. 8", "relative rotation vs truth, worst pair (camera frame / image frame)", "-",
        Num(rot, "\"", 2) + " / " + Num(rot_image, "\"", 2), "render", true);
    if (f["pixel_arcsec"].is_number()) {
      row("Section 4", "angular pixel size", "3.9\" x 3.4\"", Num(f["pixel_arcsec"].get<double>(), "\" square", 3),
          "render", true);
    }
  }
  if (out.contains("sweeps")) {
    for (const json& s : out["sweeps"]) {
      auto text = [](const json& v) {
        if (v.is_null()) return std::string("-");
        std::ostringstream os;
        os << v.get<double>();
        return os.str();
      };
      const std::string ends = text(s["skyreg_envelope_end"]);
      const std::string breaks = s["breaks_at"].is_null() ? "did not break in the swept range"
                                                           : "breaks at " + text(s["breaks_at"]);
      row("Beyond", s["title"].get<std::string>() + " [" + s["parameter"].get<std::string>() + "]",
          "envelope " + text(s["paper_envelope_end"]), "envelope " + ends + "; " + breaks, s["mode"].get<std::string>(), true);
    }
  }
  return rows;
}

}  // namespace skyreg::experiment::paper
