#include "skyreg/solve/solve_options_table.h"

#include <cmath>
#include <limits>
#include <sstream>

#include "skyreg/util/error.h"
#include "skyreg/util/strings.h"

namespace skyreg {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

// Accessors of one member (a capture-less lambda pair becomes the row's function pointers).
#define SKYREG_OPTION_MEMBER(member)                                         \
  [](const SolveOptions& o) { return static_cast<double>(o.member); },      \
      [](SolveOptions& o, double v) { o.member = static_cast<decltype(o.member)>(v); }

const SolveOptionField kTable[] = {
    {"mode", "--mode", OptionKind::kChoice, 0, 2, false, false, false, "", "auto|hinted|blind",
     "How the first camera is found: auto (hinted when the hints give a pointing, a focal length "
     "and a pixel size, else blind), hinted (the paper's; missing hints are an error) or blind "
     "(pattern index, no hints)",
     [](const SolveOptions& o) { return static_cast<double>(static_cast<int>(o.mode)); },
     [](SolveOptions& o, double v) { o.mode = static_cast<SolveMode>(static_cast<int>(v)); }},
    {"fov_min_deg", "--fov-min-deg", OptionKind::kNumber, 0, 180, false, false, false, "deg", "",
     "Blind: smallest field of view searched, across the image's larger side (0 = the pattern "
     "index's range)",
     SKYREG_OPTION_MEMBER(fov_min_deg)},
    {"fov_max_deg", "--fov-max-deg", OptionKind::kNumber, 0, 180, false, false, false, "deg", "",
     "Blind: largest field of view searched (0 = the pattern index's range)",
     SKYREG_OPTION_MEMBER(fov_max_deg)},
    {"pointing_tolerance_deg", "--pointing-tol-deg", OptionKind::kNumber, 0, 30, true, false,
     false, "deg", "", "How far the true pointing may be from the hint",
     SKYREG_OPTION_MEMBER(pointing_tolerance_deg)},
    {"focal_tolerance", "--focal-tol", OptionKind::kNumber, 0, 0.5, false, true, false, "", "",
     "Allowed relative focal-length error |f_true / f_nominal - 1|",
     SKYREG_OPTION_MEMBER(focal_tolerance)},
    {"parity", "--parity", OptionKind::kInteger, -1, 1, false, false, false, "", "",
     "Image parity: 0 solve it, 1 normal, -1 mirrored", SKYREG_OPTION_MEMBER(parity)},
    {"reference_mag_max", "--reference-mag-max", OptionKind::kNumber, -30, 99, false, false, true,
     "mag", "",
     "Faintest catalogue magnitude in the predicted map (none: the whole catalogue, or the "
     "automatic limit of reference_density_factor)",
     SKYREG_OPTION_MEMBER(reference_mag_max)},
    {"reference_density_factor", "--reference-density", OptionKind::kNumber, 0, 1e6, false, false,
     false, "", "",
     "Reference stars kept: at most this many times the usable detections (the brightest "
     "catalogue stars in the image; 0 = the whole catalogue)",
     SKYREG_OPTION_MEMBER(reference_density_factor)},
    {"max_observed_stars", "--max-observed-stars", OptionKind::kInteger, 0, 1e7, false, false,
     false, "", "", "Brightest detections passed to identification (0 = all)",
     SKYREG_OPTION_MEMBER(max_observed_stars)},
    {"exclude_flags", "--exclude-flags", OptionKind::kFlags, 0, 4294967295.0, false, false, false,
     "", "", "Detections with any of these flag bits are not used for identification (docs/detect-json.md)",
     SKYREG_OPTION_MEMBER(exclude_flags)},
    {"calibrate", "--calibrate", OptionKind::kBool, 0, 1, false, false, false, "", "",
     "Refine the camera after identification (--no-calibrate: the identification's camera)",
     SKYREG_OPTION_MEMBER(calibrate)},
    {"rematch_gate_px", "--rematch-gate-px", OptionKind::kNumber, 0, 1000, true, false, false, "px",
     "", "Gate of the re-match after identification: max(this, 5 x identification rms)",
     SKYREG_OPTION_MEMBER(rematch_gate_px)},
    {"refined_gate_px", "--refined-gate-px", OptionKind::kNumber, 0, 1000, true, false, false, "px",
     "", "Gate of the re-match after calibration: max(this, 5 x calibration rms per axis)",
     SKYREG_OPTION_MEMBER(refined_gate_px)},
    {"detection_threshold_sigma", "--threshold", OptionKind::kNumber, 0, 1e6, true, false, false,
     "sigma", "", "Detection threshold (significance of the matched-filtered image)",
     SKYREG_OPTION_MEMBER(detection.threshold_sigma)},
};

#undef SKYREG_OPTION_MEMBER

std::string Number(double v) {
  std::ostringstream os;
  os.precision(15);
  os << v;
  return os.str();
}

std::vector<std::string> Choices(const SolveOptionField& f) { return Split(f.choices, '|'); }

}  // namespace

std::span<const SolveOptionField> SolveOptionTable() { return kTable; }

const SolveOptionField* FindSolveOption(std::string_view name) {
  for (const SolveOptionField& f : kTable) {
    if (name == f.name) return &f;
  }
  return nullptr;
}

std::string OptionRangeText(const SolveOptionField& f) {
  switch (f.kind) {
    case OptionKind::kBool: return "true or false";
    case OptionKind::kFlags: return "an integer bit mask in [0, 4294967295]";
    case OptionKind::kChoice: {
      const std::vector<std::string> c = Choices(f);
      std::string out;
      for (size_t i = 0; i < c.size(); ++i) {
        out += (i == 0 ? "" : i + 1 == c.size() ? " or " : ", ") + c[i];
      }
      return out;
    }
    case OptionKind::kInteger:
    case OptionKind::kNumber: break;
  }
  std::string out = f.kind == OptionKind::kInteger ? "an integer in " : "a finite number in ";
  // Appended piece by piece: GCC 12's -Wrestrict misfires on `const char* + std::string&&`.
  out += f.lo_open ? "(" : "[";
  out += Number(f.lo);
  out += ", ";
  out += Number(f.hi);
  out += f.hi_open ? ")" : "]";
  return out;
}

std::string OptionDefaultText(const SolveOptionField& f) {
  const double v = f.get(SolveOptions{});
  if (f.infinity_is_unset && std::isinf(v)) return "none";
  if (f.kind == OptionKind::kBool) return v != 0 ? "true" : "false";
  if (f.kind == OptionKind::kChoice) return Choices(f).at(static_cast<size_t>(v));
  return Number(v);
}

std::string OptionHelpText(const SolveOptionField& f) {
  std::string out = f.doc;
  out += std::string("; ") + OptionRangeText(f);
  if (*f.unit) out += std::string(" ") + f.unit;
  out += "; default " + OptionDefaultText(f);
  return out;
}

void CheckOptionValue(const SolveOptionField& f, double v, std::string_view where) {
  if (f.infinity_is_unset && v == kInf) return;
  bool ok = std::isfinite(v);
  switch (f.kind) {
    case OptionKind::kBool: ok = ok && (v == 0 || v == 1); break;
    case OptionKind::kChoice: ok = ok && v >= 0 && v < static_cast<double>(Choices(f).size()) && v == std::floor(v); break;
    case OptionKind::kFlags: ok = ok && v >= 0 && v <= 4294967295.0 && v == std::floor(v); break;
    case OptionKind::kInteger:
      ok = ok && v == std::floor(v);
      [[fallthrough]];
    case OptionKind::kNumber:
      ok = ok && (f.lo_open ? v > f.lo : v >= f.lo) && (f.hi_open ? v < f.hi : v <= f.hi);
      break;
  }
  SKYREG_REQUIRE(ok, where << ": must be " << OptionRangeText(f) << (*f.unit ? " " : "") << f.unit
                           << ", got " << Number(v));
}

double ParseOptionText(const SolveOptionField& f, std::string_view text, std::string_view where) {
  const std::string_view t = Trim(text);
  double v = 0;
  try {
    switch (f.kind) {
      case OptionKind::kBool:
        if (t == "true" || t == "1") v = 1;
        else if (t == "false" || t == "0") v = 0;
        else throw InputError("not a boolean");
        break;
      case OptionKind::kChoice: {
        const std::vector<std::string> c = Choices(f);
        size_t i = 0;
        while (i < c.size() && c[i] != t) ++i;
        if (i == c.size()) throw InputError("not a choice");
        v = static_cast<double>(i);
        break;
      }
      case OptionKind::kInteger:
      case OptionKind::kFlags:
        v = static_cast<double>(ParseInt(t, where));
        break;
      case OptionKind::kNumber:
        v = ParseDouble(t, where);
        break;
    }
  } catch (const InputError&) {
    throw InputError(std::string(where) + ": expected " + OptionRangeText(f) + (*f.unit ? " " : "") +
                     f.unit + ", got '" + std::string(t) + "'");
  }
  CheckOptionValue(f, v, where);
  return v;
}

nlohmann::json OptionValueToJson(const SolveOptionField& f, double v) {
  switch (f.kind) {
    case OptionKind::kBool: return v != 0;
    case OptionKind::kChoice: return Choices(f).at(static_cast<size_t>(v));
    case OptionKind::kInteger: return static_cast<long long>(v);
    case OptionKind::kFlags: return static_cast<unsigned long long>(v);
    case OptionKind::kNumber: break;
  }
  if (!std::isfinite(v)) return nullptr;  // infinity_is_unset (Check refuses the others)
  return v;
}

double OptionValueFromJson(const SolveOptionField& f, const nlohmann::json& j, std::string_view where) {
  // Built piece by piece: GCC 12's -Wrestrict misfires on `const char* + std::string&&`.
  std::string got;
  if (j.is_string()) {
    got = "\"";
    got += j.get<std::string>().substr(0, 40);
    got += "\"";
  } else {
    got = j.type_name();
  }
  if (j.is_number()) got = Number(j.get<double>());
  double v = 0;
  bool ok = true;
  switch (f.kind) {
    case OptionKind::kBool:
      ok = j.is_boolean();
      if (ok) v = j.get<bool>() ? 1 : 0;
      break;
    case OptionKind::kChoice: {
      ok = false;
      if (j.is_string()) {
        const std::vector<std::string> c = Choices(f);
        for (size_t i = 0; i < c.size(); ++i) {
          if (c[i] == j.get<std::string>()) {
            v = static_cast<double>(i);
            ok = true;
          }
        }
      }
      break;
    }
    case OptionKind::kInteger:
    case OptionKind::kFlags:
      // A JSON integer, or a float with an integral value (1.0); 1.5 is refused by the check.
      ok = j.is_number();
      if (ok) v = j.get<double>();
      break;
    case OptionKind::kNumber:
      if (j.is_null() && f.infinity_is_unset) return kInf;
      ok = j.is_number();
      if (ok) v = j.get<double>();
      break;
  }
  SKYREG_REQUIRE(ok, where << ": must be " << OptionRangeText(f) << (*f.unit ? " " : "") << f.unit
                           << (f.infinity_is_unset ? " or null" : "") << ", got " << got);
  CheckOptionValue(f, v, where);
  return v;
}

}  // namespace skyreg
