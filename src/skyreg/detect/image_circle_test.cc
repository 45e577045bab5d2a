// FindImageCircle on frames built with a known disc (the truth is the construction): a clean
// circular fisheye, one whose sky fades toward a soft rim with a glowing arc beyond it, one cut
// by the frame's top and bottom, one with trees in front of the rim, and frames that have no
// circle (a uniform sky, a perspective lens's smooth vignetting, a frame of noise).
#include "skyreg/detect/image_circle.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

namespace skyreg {
namespace {

struct Disc {
  double cx = 0, cy = 0, r = 0;
  double sky = 300, dark = 256;
  double rim_fade = 0;    // sky level falls to (1 - rim_fade) of the centre's at the rim (linear
                          // over the last 8 % of the radius)
  double soft_px = 0.7;   // edge blur (logistic width)
  double noise = 3;
};

Image RenderDisc(int w, int h, const Disc& d, unsigned seed = 1) {
  std::mt19937 rng(seed);
  std::normal_distribution<float> gauss(0.0f, 1.0f);
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  Image image(w, h);
  for (int v = 0; v < h; ++v) {
    for (int u = 0; u < w; ++u) {
      const double rho = std::hypot(u - d.cx, v - d.cy);
      double level = d.sky;
      const double fade_start = 0.92 * d.r;
      if (d.rim_fade > 0 && rho > fade_start) {
        level = d.sky - (d.sky - d.dark) * d.rim_fade * std::min(1.0, (rho - fade_start) / (d.r - fade_start));
      }
      const double inside = 1.0 / (1.0 + std::exp((rho - d.r) / d.soft_px));
      image.at(u, v) = static_cast<float>(d.dark + (level - d.dark) * inside + d.noise * gauss(rng));
    }
  }
  // Stars: a few hundred small bright spots inside the disc.
  for (int k = 0; k < 400; ++k) {
    const double a = 2 * M_PI * uniform(rng), rr = d.r * std::sqrt(uniform(rng)) * 0.98;
    const int u = static_cast<int>(d.cx + rr * std::cos(a)), v = static_cast<int>(d.cy + rr * std::sin(a));
    for (int dv = -1; dv <= 1; ++dv) {
      for (int du = -1; du <= 1; ++du) {
        if (u + du >= 0 && u + du < w && v + dv >= 0 && v + dv < h) image.at(u + du, v + dv) += 2000.0f;
      }
    }
  }
  return image;
}

// The rim is where the level is 5 % of the way from the dark to the sky just inside: on a
// logistic edge of width s that is s ln(19) beyond its middle.
double FivePercentEdge(const Disc& d) { return d.r + d.soft_px * std::log(19.0); }

TEST(ImageCircle, CleanCircularFisheyeToAFractionOfAPixel) {
  Disc d{.cx = 517.3, .cy = 503.8, .r = 480.0};
  const Image image = RenderDisc(1024, 1024, d);
  std::string why;
  const std::optional<ImageCircle> c = FindImageCircle(image, {}, &why);
  ASSERT_TRUE(c) << why;
  EXPECT_NEAR(c->cx_px, d.cx, 0.3);
  EXPECT_NEAR(c->cy_px, d.cy, 0.3);
  EXPECT_NEAR(c->radius_px, FivePercentEdge(d), 0.5);
  EXPECT_LT(c->rms_px, 0.5);
  EXPECT_GT(c->coverage_deg, 350);
  EXPECT_DOUBLE_EQ(c->RadiusAbout(c->cx_px + 3, c->cy_px - 4), c->radius_px - 5);
  EXPECT_DOUBLE_EQ(c->RadiusAbout(c->cx_px + c->radius_px + 1, c->cy_px), 0.0);
}

TEST(ImageCircle, FadingRimWithAGlowBeyondItEndsWhereTheSkyDoes) {
  Disc d{.cx = 700.0, .cy = 690.0, .r = 640.0, .sky = 30, .dark = 0, .rim_fade = 0.85,
         .soft_px = 3.0, .noise = 1.0};
  Image image = RenderDisc(1400, 1400, d, 2);
  // A glowing arc 15 px beyond the rim over a quarter of it (an internal reflection).
  for (int k = 0; k < 2000; ++k) {
    const double a = -0.25 * M_PI + 0.5 * M_PI * k / 2000.0;
    for (double t = d.r + 12; t < d.r + 18; t += 0.5) {
      const int u = static_cast<int>(d.cx + t * std::cos(a)), v = static_cast<int>(d.cy + t * std::sin(a));
      if (u >= 0 && u < 1400 && v >= 0 && v < 1400) image.at(u, v) = 40.0f;
    }
  }
  std::string why;
  const std::optional<ImageCircle> c = FindImageCircle(image, {}, &why);
  ASSERT_TRUE(c) << why;
  EXPECT_NEAR(c->cx_px, d.cx, 1.0);
  EXPECT_NEAR(c->cy_px, d.cy, 1.0);
  // The faded sky (15 % of the centre's level at the rim) is still sky: the circle reaches it
  // (and stops a few blur widths beyond the rim's middle, where the level is nearly dark), not
  // at the fade's half level 40 px inside, nor at the glow beyond.
  EXPECT_GT(c->radius_px, d.r);
  EXPECT_LT(c->radius_px, d.r + 3 * d.soft_px);
}

TEST(ImageCircle, CircleCutByTheFrameAndTreesInFrontOfTheRim) {
  // A 1936 x 1096 frame whose disc (r 600) is cut at the top and bottom, trees at one side.
  Disc d{.cx = 968.0, .cy = 548.0, .r = 600.0};
  Image image = RenderDisc(1936, 1096, d, 3);
  for (int v = 300; v < 800; ++v) {
    for (int u = 368; u < 368 + 60 + (v % 37); ++u) image.at(u, v) = 258.0f;  // dark trunks
  }
  std::string why;
  const std::optional<ImageCircle> c = FindImageCircle(image, {}, &why);
  ASSERT_TRUE(c) << why;
  EXPECT_NEAR(c->cx_px, d.cx, 1.0);
  EXPECT_NEAR(c->cy_px, d.cy, 1.0);
  EXPECT_NEAR(c->radius_px, FivePercentEdge(d), 0.6);
  // The cut arcs (48 deg at the top and at the bottom) give no points: the largest gap is one.
  EXPECT_LT(c->coverage_deg, 315);
}

TEST(ImageCircle, FramesWithoutACircleSayWhy) {
  std::mt19937 rng(4);
  std::normal_distribution<float> gauss(0.0f, 3.0f);
  Image uniform(800, 600);
  for (float& p : uniform.pixels) p = 300.0f + gauss(rng);
  std::string why;
  EXPECT_FALSE(FindImageCircle(uniform, {}, &why));
  EXPECT_NE(why.find("no dark surround"), std::string::npos) << why;
  // A perspective lens's vignetting: cos^4 of the field angle over a wide frame, down to
  // near the bias level in the corners (a gradual fall, not a rim).
  Image vignetted(1200, 800);
  for (int v = 0; v < 800; ++v) {
    for (int u = 0; u < 1200; ++u) {
      const double t = std::atan(std::hypot(u - 600.0, v - 400.0) / 420.0);
      vignetted.at(u, v) = static_cast<float>(256 + 200 * std::pow(std::cos(t), 8) + gauss(rng));
    }
  }
  EXPECT_FALSE(FindImageCircle(vignetted, {}, &why)) << "found a circle in vignetting";
  EXPECT_FALSE(why.empty());
  // Tiny and empty frames.
  EXPECT_FALSE(FindImageCircle(Image(32, 32, 1.0f), {}, &why));
  Image blank(400, 400, std::nanf(""));
  EXPECT_FALSE(FindImageCircle(blank, {}, &why));
}

TEST(ImageCircle, RejectsBadOptions) {
  ImageCircleOptions o;
  o.min_points = 2;
  EXPECT_THROW(o.Check(), std::exception);
  o = {};
  o.min_coverage_deg = 400;
  EXPECT_THROW(o.Check(), std::exception);
}

}  // namespace
}  // namespace skyreg
