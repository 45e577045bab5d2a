// Tests of the predicted star map. Ground truth: the paper's printed pointing (Alnilam at the
// mount's az/el lands on the principal point) and the map's own stated contract (order, field).
// Pixel positions against astropy are checked through the renderer in simulate_test.cc, which
// draws every star where PredictStarMap puts it.
#include "skyreg/predict/predicted_map.h"

#include <filesystem>

#include <gtest/gtest.h>

#include "eval/testing/test_util.h"
#include "skyreg/camera/pointing.h"
#include "skyreg/sky/time.h"
#include "skyreg/util/error.h"
#include "skyreg/util/paths.h"
#include "skyreg/util/units.h"

namespace skyreg {
namespace {

using testing::DefaultCatalog;

TEST(PredictedMap, NominalMapOfPaperFieldHasAlnilamAtCentre) {
  SKYREG_SKIP_WITHOUT_DEFAULT_CATALOG();
  // No refraction: at this time Alnilam stands at the mount pointing, so with roll about the
  // boresight it must land on the principal point to the precision of the printed az/el
  // (1e-4 deg = 0.36 arcsec = 0.1 px at 400 mm).
  const ObservedFrame frame(Site{116.4075 * kDegToRad, 39.904 * kDegToRad, 0}, ParseIsoUtc("2016-12-07T15:09:29Z"));
  const Intrinsics k = Intrinsics::FromNominal(400, 6.5, 4608, 3702);
  const auto cam_from_enu = CamFromEnuFromMount({146.3578 * kDegToRad, 43.5525 * kDegToRad, -24.3 * kDegToRad});
  PredictedMapOptions options;
  options.margin_deg = 0.05;  // 3 arcmin, as the paper
  const PredictedMap map = PredictStarMap(DefaultCatalog(), frame, k, cam_from_enu, options);
  ASSERT_FALSE(map.stars.empty());
  const PredictedStar* alnilam = nullptr;
  for (const PredictedStar& s : map.stars) if (s.name == "Alnilam") alnilam = &s;
  ASSERT_NE(alnilam, nullptr);
  EXPECT_NEAR(alnilam->uv_px.x(), k.cx, 2.0);  // a few px: the paper prints az/el to 1e-4 deg
  EXPECT_NEAR(alnilam->uv_px.y(), k.cy, 2.0);
  // Sorted by magnitude, all within the widened field, and in_image flags consistent.
  for (size_t i = 1; i < map.stars.size(); ++i) EXPECT_LE(map.stars[i - 1].mag, map.stars[i].mag);
  for (const PredictedStar& s : map.stars) {
    EXPECT_TRUE(k.IsInImage(s.uv_px, -map.summary.margin_px));
    EXPECT_EQ(s.in_image, k.IsInImage(s.uv_px));
  }
  EXPECT_GT(map.summary.kept - map.summary.in_image, 0u);  // the margin adds stars
  PredictedMapOptions bad;
  bad.margin_deg = -1;
  EXPECT_THROW(PredictStarMap(DefaultCatalog(), frame, k, cam_from_enu, bad), InputError);
}

}  // namespace
}  // namespace skyreg
