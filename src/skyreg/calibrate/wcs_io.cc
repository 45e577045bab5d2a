// skyreg/calibrate/wcs_io.cc: the wcslib / cfitsio facade of the WCS output (see wcs.h).
// wcslib and cfitsio headers appear only in this file; their status codes become InputError
// carrying the library's own message.
#include <wcslib/wcs.h>
#include <wcslib/wcshdr.h>
#include <wcslib/wcsutil.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>
#include <utility>
#include <vector>

#include "skyreg/calibrate/wcs.h"
#include "skyreg/calibrate/wcs_internal.h"
#include "skyreg/util/cfitsio_api.h"
#include "skyreg/util/error.h"
#include "skyreg/util/output_file.h"

namespace skyreg {
namespace {

// RAII for wcsprm.
class Wcsprm {
 public:
  Wcsprm() {
    wcs_.flag = -1;
    const int status = wcsini(1, 2, &wcs_);
    SKYREG_CHECK(status == 0, "wcsini: " << wcs_errmsg[status]);
  }
  ~Wcsprm() { wcsfree(&wcs_); }
  Wcsprm(const Wcsprm&) = delete;
  Wcsprm& operator=(const Wcsprm&) = delete;
  wcsprm* get() { return &wcs_; }

 private:
  wcsprm wcs_{};
};

// The celestial axes in projection `code` (three letters, wcslib's: TAN, ARC, ZEA, STG, SIN).
void SetProjection(wcsprm* wcs, const std::string& code, double crval_ra_deg,
                   double crval_dec_deg, const std::vector<double>& pv2) {
  SKYREG_CHECK(code.size() == 3, "WCS projection code '" << code << "'");
  std::snprintf(wcs->ctype[0], sizeof wcs->ctype[0], "RA---%s", code.c_str());
  std::snprintf(wcs->ctype[1], sizeof wcs->ctype[1], "DEC--%s", code.c_str());
  std::strcpy(wcs->cunit[0], "deg");
  std::strcpy(wcs->cunit[1], "deg");
  wcs->crval[0] = crval_ra_deg;
  wcs->crval[1] = crval_dec_deg;
  SKYREG_CHECK(static_cast<int>(pv2.size()) <= std::min(wcs->npvmax, 21),
               "ZPN with " << pv2.size() << " coefficients");  // PV2_0 .. PV2_20 (Paper II)
  wcs->npv = 0;
  for (size_t m = 0; m < pv2.size(); ++m) {
    if (pv2[m] == 0) continue;
    wcs->pv[wcs->npv].i = 2;  // the latitude axis carries ZPN's coefficients
    wcs->pv[wcs->npv].m = static_cast<int>(m);
    wcs->pv[wcs->npv].value = pv2[m];
    ++wcs->npv;
  }
}

void WcsRequire(int status, const char* what) {
  SKYREG_REQUIRE(status == 0, "wcslib " << what << " failed: " << wcs_errmsg[status]);
}

// One 80-character keyrecord.
std::string Card(const std::string& text) {
  std::string card = text.substr(0, 80);
  card.resize(80, ' ');
  return card;
}
std::string IntCard(const std::string& key, long value, const std::string& comment) {
  char buffer[96];
  std::snprintf(buffer, sizeof buffer, "%-8.8s= %20ld / %s", key.c_str(), value, comment.c_str());
  return Card(buffer);
}
// FITS logical card: T or F right-justified in column 30 (FITS 4.0 sec. 4.2.2).
std::string LogicalCard(const std::string& key, bool value, const std::string& comment) {
  char buffer[96];
  std::snprintf(
      buffer, sizeof buffer, "%-8.8s= %20s / %s", key.c_str(), value ? "T" : "F", comment.c_str());
  return Card(buffer);
}
// FITS files are sequences of 2880-byte blocks (FITS 4.0 sec. 3.1).
constexpr size_t kFitsBlock = 2880;
std::string RealCard(const std::string& key, double value, const std::string& comment = "") {
  char buffer[96];
  std::snprintf(buffer,
                sizeof buffer,
                "%-8.8s= %20.13E%s%s",
                key.c_str(),
                value,
                comment.empty() ? "" : " / ",
                comment.c_str());
  return Card(buffer);
}
std::string StringCard(const std::string& key,
                       const std::string& value,
                       const std::string& comment) {
  char buffer[96];
  const std::string quoted =
      "'" + value + std::string(value.size() < 8 ? 8 - value.size() : 0, ' ') + "'";
  std::snprintf(
      buffer, sizeof buffer, "%-8.8s= %-20s / %s", key.c_str(), quoted.c_str(), comment.c_str());
  return Card(buffer);
}

void SipCards(const char* name,
              int order,
              const Eigen::MatrixXd& m,
              int lowest,
              std::vector<std::string>* cards) {
  cards->push_back(IntCard(std::string(name) + "_ORDER", order, "SIP polynomial order"));
  for (int degree = lowest; degree <= order; ++degree) {
    for (int q = 0; q <= degree; ++q) {
      const int p = degree - q;
      cards->push_back(
          RealCard(std::string(name) + "_" + std::to_string(p) + "_" + std::to_string(q), m(p, q)));
    }
  }
}

// The CTYPE card's comment: the projection's name (Calabretta & Greisen 2002, Paper II).
std::string ProjectionComment(const std::string& code) {
  const char* name = code == "TAN"   ? "gnomonic"
                     : code == "ARC" ? "zenithal equidistant"
                     : code == "ZEA" ? "zenithal equal-area"
                     : code == "STG" ? "stereographic"
                     : code == "SIN" ? "orthographic"
                     : code == "ZPN" ? "zenithal polynomial"
                                     : "";
  if (code == "TAN") return "TAN (gnomonic) projection + SIP distortion";
  return std::string(name) + " projection + SIP distortion";  // fits the 47 columns
}

// cfitsio status -> InputError with cfitsio's message stack.
void FitsRequire(int status, const std::string& what) {
  if (status == 0) return;
  char text[FLEN_STATUS] = {0};
  Cfitsio().fits_get_errstatus(status, text);
  std::string stack;
  char message[FLEN_ERRMSG];
  while (Cfitsio().fits_read_errmsg(message)) stack += std::string(" | ") + message;
  SKYREG_REQUIRE(false, what << ": cfitsio: " << text << stack);
}

struct FitsCloser {
  fitsfile* file = nullptr;
  ~FitsCloser() {
    int status = 0;
    if (file) Cfitsio().fits_close_file(file, &status);
  }
};

void WriteCards(fitsfile* file, const WcsSolution& wcs, const std::string& path) {
  int status = 0;
  for (const std::string& card : wcs.HeaderCards()) {
    Cfitsio().fits_write_record(file, card.c_str(), &status);
    FitsRequire(status, path + ": writing '" + card.substr(0, 8) + "'");
  }
}

// Removes WCS and SIP keywords from the current HDU (absent ones are fine).
void DeleteWcsKeywords(fitsfile* file) {
  std::vector<std::string> keys = {"WCSAXES",
                                   "LONPOLE",
                                   "LATPOLE",
                                   "RADESYS",
                                   "RADECSYS",
                                   "EQUINOX",
                                   "EPOCH",
                                   "A_ORDER",
                                   "B_ORDER",
                                   "AP_ORDER",
                                   "BP_ORDER",
                                   "A_DMAX",
                                   "B_DMAX",
                                   "IMAGEW",
                                   "IMAGEH",
                                   "MJDREF",
                                   "DATEREF",
                                   "MJDREFI",
                                   "MJDREFF"};
  for (const char* base : {"CTYPE", "CUNIT", "CRPIX", "CRVAL", "CDELT", "CROTA"}) {
    for (int i = 1; i <= 2; ++i) keys.push_back(base + std::to_string(i));
  }
  for (int i = 1; i <= 2; ++i) {
    for (int j = 1; j <= 2; ++j) {
      keys.push_back("CD" + std::to_string(i) + "_" + std::to_string(j));
      keys.push_back("PC" + std::to_string(i) + "_" + std::to_string(j));
    }
    for (int m = 0; m <= 40; ++m)
      keys.push_back("PV" + std::to_string(i) + "_" + std::to_string(m));
  }
  for (const char* base : {"A_", "B_", "AP_", "BP_"}) {
    for (int p = 0; p <= 9; ++p) {
      for (int q = 0; p + q <= 9; ++q) {
        keys.push_back(base + std::to_string(p) + "_" + std::to_string(q));
      }
    }
  }
  for (const std::string& key : keys) {
    int status = 0;
    while (status == 0) Cfitsio().fits_delete_key(file, key.c_str(), &status);  // duplicates too
    Cfitsio().fits_clear_errmsg();
  }
}

}  // namespace

namespace calibrate_internal {

std::vector<Eigen::Vector2d> ProjectIntermediate(const std::string& projection,
                                                 double crval_ra_deg,
                                                 double crval_dec_deg,
                                                 const std::vector<Eigen::Vector2d>& radec_deg,
                                                 const std::vector<double>& pv2) {
  Wcsprm holder;
  wcsprm* wcs = holder.get();
  SetProjection(wcs, projection, crval_ra_deg, crval_dec_deg, pv2);
  wcs->crpix[0] = 0;
  wcs->crpix[1] = 0;  // pixcrd = intermediate world coordinates (unit PC and CDELT)
  WcsRequire(wcsset(wcs), "wcsset (intermediate coordinates)");
  const int n = static_cast<int>(radec_deg.size());
  std::vector<double> world(2 * n), phi(n), theta(n), imgcrd(2 * n), pixcrd(2 * n);
  std::vector<int> stat(n);
  for (int i = 0; i < n; ++i) {
    world[2 * i] = radec_deg[i].x();
    world[2 * i + 1] = radec_deg[i].y();
  }
  std::vector<Eigen::Vector2d> xy(n, Eigen::Vector2d::Constant(std::nan("")));
  if (n == 0) return xy;
  const int status = wcss2p(
      wcs, n, 2, world.data(), phi.data(), theta.data(), imgcrd.data(), pixcrd.data(), stat.data());
  SKYREG_REQUIRE(status == 0 || status == 9, "wcslib wcss2p failed: " << wcs_errmsg[status]);
  for (int i = 0; i < n; ++i) {
    if (stat[i] == 0) xy[i] = {imgcrd[2 * i], imgcrd[2 * i + 1]};
  }
  return xy;
}

}  // namespace calibrate_internal

std::vector<std::string> WcsSolution::HeaderCards() const {
  Wcsprm holder;
  wcsprm* wcs = holder.get();
  SetProjection(wcs, projection, crval_ra_deg, crval_dec_deg, pv2);
  wcs->crpix[0] = crpix1;
  wcs->crpix[1] = crpix2;
  wcs->altlin = 2;  // CDi_j given
  wcs->cd[0] = cd_deg(0, 0);
  wcs->cd[1] = cd_deg(0, 1);
  wcs->cd[2] = cd_deg(1, 0);
  wcs->cd[3] = cd_deg(1, 1);
  std::strcpy(wcs->radesys, "ICRS");
  if (std::isfinite(mjd_obs)) wcs->mjdobs = mjd_obs;
  std::snprintf(wcs->dateobs, sizeof wcs->dateobs, "%s", date_obs.c_str());
  if (!date_obs.empty()) std::strcpy(wcs->timesys, "UTC");
  WcsRequire(wcsset(wcs), "wcsset");
  int nkeyrec = 0;
  char* header = nullptr;
  WcsRequire(wcshdo(WCSHDO_P14 | WCSHDO_safe, wcs, &nkeyrec, &header), "wcshdo");
  std::vector<std::string> cards;
  for (int i = 0; i < nkeyrec; ++i) {
    std::string card(header + 80 * i, 80);
    // wcsset turns the CD matrix into PCi_j with CDELTi = 1 and wcshdo writes that form; write
    // it back as CDi_j (the form astrometry.net's SIP headers use; equal values since CDELT =
    // 1), because Paper I forbids mixing CDi_j with CDELTi and some SIP readers want CD.
    if (card.rfind("CDELT", 0) == 0) continue;
    if (card.rfind("PC", 0) == 0 && card[3] == '_') {
      const std::string key = "CD" + card.substr(2, 3);
      const size_t slash = card.find('/');
      card = Card(key + card.substr(5, slash - 5) + "/ Linear transformation, deg per pixel");
    }
    if (sip_order > 0 && card.rfind("CTYPE1  ", 0) == 0) {
      card = StringCard("CTYPE1", "RA---" + projection + "-SIP", ProjectionComment(projection));
    } else if (sip_order > 0 && card.rfind("CTYPE2  ", 0) == 0) {
      card = StringCard("CTYPE2", "DEC--" + projection + "-SIP", ProjectionComment(projection));
    }
    cards.push_back(card);
  }
  wcsdealloc(header);
  if (sip_order > 0) {
    SipCards("A", sip_order, sip_a, 2, &cards);
    SipCards("B", sip_order, sip_b, 2, &cards);
    SipCards("AP", sip_inverse_order, sip_ap, 1, &cards);
    SipCards("BP", sip_inverse_order, sip_bp, 1, &cards);
  }
  cards.push_back(IntCard("IMAGEW", width, "image width, pixels"));
  cards.push_back(IntCard("IMAGEH", height, "image height, pixels"));
  cards.push_back(Card("COMMENT skyreg calibrate: astrometric ICRS at the observation epoch"));
  for (size_t start = 0; start < message.size(); start += 72) {
    cards.push_back(Card("COMMENT " + message.substr(start, 72)));
  }
  return cards;
}

void WriteWcsHeader(const std::string& path, const WcsSolution& wcs) {
  // Written by hand, not through cfitsio: this is the one FITS write of a JPEG/TIFF solve with
  // --wcs, and opening cfitsio (Debian's pulls libcurl-gnutls and ~30 libraries) cost 7.6 ms of
  // the 41 ms orion_belt blind solve (perf stat -r 30, idle). The file is only a primary header
  // with no data (FITS 4.0 sec. 3.3, 4.4.1): the mandatory SIMPLE / BITPIX / NAXIS cards, EXTEND,
  // the cards HeaderCards() already formats (wcslib's wcshdo plus our SIP cards, 80 characters
  // each), END, and spaces up to a multiple of 2880 bytes. wcs_test checks it against the
  // cfitsio-written form with cfitsio and astropy. AddWcsToFits (editing a real FITS file) and
  // every reader still use cfitsio.
  std::vector<std::string> cards = {
      LogicalCard("SIMPLE", true, "file does conform to FITS standard"),
      IntCard("BITPIX", 8, "number of bits per data pixel"),
      IntCard("NAXIS", 0, "number of data axes"),
      LogicalCard("EXTEND", true, "FITS dataset may contain extensions")};
  for (std::string& card : wcs.HeaderCards()) cards.push_back(std::move(card));
  cards.push_back(Card("END"));
  std::string header;
  for (std::string& card : cards) {
    // Header text is printable ASCII only (FITS 4.0 sec. 4.1.1): any other byte (a UTF-8 path
    // in a COMMENT) becomes a space, as cfitsio's fits_write_record does.
    for (char& c : card) {
      if (c < 0x20 || c > 0x7e) c = ' ';
    }
    header += card;
  }
  header.resize((header.size() + kFitsBlock - 1) / kFitsBlock * kFitsBlock, ' ');

  OutputFile output(path, "WCS file");
  {
    std::ofstream out(output.temporary(), std::ios::binary | std::ios::trunc);
    SKYREG_REQUIRE(out, path << ": cannot open for writing");
    out.write(header.data(), static_cast<std::streamsize>(header.size()));
    out.flush();
    SKYREG_REQUIRE(out, path << ": write failed (disk full?)");
  }
  output.Commit();
}

void AddWcsToFits(const std::string& src, const std::string& dst, const WcsSolution& wcs) {
  // Output checked first (a directory or a missing parent is refused before any work).
  OutputFile output(dst, "FITS file");
  output.RemoveTemporary();
  int status = 0;
  FitsCloser in;
  // fits_open_diskfile: "img[1].fits" is a file name, not an HDU selector.
  Cfitsio().fits_open_diskfile(&in.file, src.c_str(), READONLY, &status);
  FitsRequire(status, src + ": cannot open");
  // The first HDU holding a 2-D image, checked before anything is written.
  int n_hdus = 0;
  Cfitsio().fits_get_num_hdus(in.file, &n_hdus, &status);
  FitsRequire(status, src + ": counting HDUs");
  int image_hdu = 0;
  for (int hdu = 1; hdu <= n_hdus && image_hdu == 0; ++hdu) {
    int type = 0, naxis = 0;
    Cfitsio().fits_movabs_hdu(in.file, hdu, &type, &status);
    FitsRequire(status, src + ": moving to HDU " + std::to_string(hdu));
    if (type != IMAGE_HDU) continue;
    Cfitsio().fits_get_img_dim(in.file, &naxis, &status);
    FitsRequire(status, src + ": reading NAXIS");
    if (naxis < 2) continue;
    long naxes[2] = {0, 0};
    Cfitsio().fits_get_img_size(in.file, 2, naxes, &status);
    FitsRequire(status, src + ": reading the image size");
    SKYREG_REQUIRE(naxes[0] == wcs.width && naxes[1] == wcs.height,
                   src << ": image is " << naxes[0] << " x " << naxes[1]
                       << " (NAXIS1 x NAXIS2), the WCS is for " << wcs.width << " x "
                       << wcs.height);
    image_hdu = hdu;
  }
  SKYREG_REQUIRE(image_hdu > 0, src << ": no 2-D image HDU to carry the WCS");
  // A copy of every HDU under the temporary name, renamed over dst when complete (also when
  // dst is src: the original stays intact until the edited copy is whole).
  {
    FitsCloser out;
    const std::string temporary = output.temporary().string();
    Cfitsio().fits_create_diskfile(&out.file, temporary.c_str(), &status);
    FitsRequire(status, dst + ": cannot create");
    Cfitsio().fits_copy_file(in.file, out.file, 1, 1, 1, &status);
    FitsRequire(status, dst + ": copying " + src);
    int type = 0;
    Cfitsio().fits_movabs_hdu(out.file, image_hdu, &type, &status);
    FitsRequire(status, dst + ": moving to HDU " + std::to_string(image_hdu));
    DeleteWcsKeywords(out.file);
    WriteCards(out.file, wcs, dst);
    Cfitsio().fits_close_file(out.file, &status);
    out.file = nullptr;
    FitsRequire(status, dst + ": closing");
  }
  output.Commit();
}

}  // namespace skyreg
