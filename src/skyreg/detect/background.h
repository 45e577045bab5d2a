// skyreg/detect/background.h: sky background and noise maps, as Source Extractor and SEP make
// them (Bertin & Arnouts 1996, A&AS 117, 393, sec. 3.1; Barbary 2016, JOSS 1, 58).
//
// The image is cut into a mesh of square cells. In each cell the pixel values are sigma-clipped
// (+-3 sigma about the median, iterated to convergence) and the background is estimated as the
// mode 2.5 median - 1.5 mean (or the median when the clipped distribution is very skewed,
// |mean - median| > 0.3 sigma, i.e. crowded), the noise as the clipped standard deviation.
// The coarse maps are median-filtered over 3x3 cells (to remove cells biased by a bright star)
// and interpolated to every pixel with a bicubic (natural cubic spline) surface.
// The cell statistics come from a histogram of the cell's values (one pass over the pixels):
// bins of 1 ADU centred on the integers for integer-valued data (so a median tied on an
// integer is interpolated as if each tied value were spread over +-1/2 ADU), else of 1/16 of
// a first robust sigma; clipping and the median then run on the bins.
#pragma once

#include <cmath>
#include <vector>

#include "skyreg/image/image.h"

namespace skyreg {

struct BackgroundOptions {
  // Side of a mesh cell in pixels; must exceed a few PSF widths and be smaller than background
  // structure (SExtractor recommends 32-256).
  int mesh_px = 64;
  // Median filter over this many cells (odd; 1 = none).
  int filter_cells = 3;
  // Clipping threshold in sigma.
  double clip_sigma = 3.0;
  // Threads (0 = all hardware threads).
  int num_threads = 0;
  void Check() const;
};

// The background and noise surfaces. They are not stored per pixel (two 68 MB maps for a
// 17 Mpx frame cost more to allocate and fault in than the whole detection): for every image
// row the mesh columns' splines are evaluated once (nx node values and the row spline's second
// derivatives, a few floats per row), so a pixel costs one cubic evaluation and a whole row a
// vectorised sweep.
class BackgroundMap {
 public:
  BackgroundMap() = default;

  int width() const { return width_; }
  int height() const { return height_; }
  int mesh_nx() const { return nx_; }
  int mesh_ny() const { return ny_; }
  double global_background() const { return global_background_; }  // median of mesh values
  double global_rms() const { return global_rms_; }                // median of mesh rms
  // The image's largest pixel value (NaN ignored, infinities count) and how many pixels hold
  // it, gathered in the same pass (for the automatic saturation level).
  float pixel_maximum() const { return pixel_maximum_; }
  long long pixel_maximum_count() const { return pixel_maximum_count_; }

  // At one pixel (u, v inside the image), ADU.
  float Background(int u, int v) const { return At(back_, u, v); }
  float Rms(int u, int v) const { return At(rms_, u, v); }
  // A whole row v: background[u] and rms[u] for u in [0, width); either may be null.
  void Row(int v, float* background, float* rms) const;
  // out[u] = in[u] - background(u, v) for u in [0, width), a non-finite difference (a NaN or
  // infinite pixel) as 0, i.e. as the background: the matched filter's input row, in one pass.
  void SubtractRow(int v, const float* in, float* out) const;
  // Full-resolution images (for tests and previews; the pipeline never needs them).
  Image RenderBackground() const;
  Image RenderRms() const;

 private:
  friend BackgroundMap EstimateBackground(const Image&, const BackgroundOptions&);
  // One surface: per row v, nodes[v * (nx + 1) + i] (node values) and second[...] (row spline
  // second derivatives), i in [0, nx]; entry nx pads the last segment when nx == 1.
  struct Surface {
    std::vector<float> nodes;
    std::vector<float> second;
    float floor = 0.0f;  // values are clamped to at least this (rms only)
  };
  float At(const Surface& s, int u, int v) const;
  void RowOf(const Surface& s, int v, float* out) const;
  void Build(Surface& s, const std::vector<float>& grid, float floor, int threads);

  int width_ = 0, height_ = 0, nx_ = 0, ny_ = 0;
  double global_background_ = 0.0, global_rms_ = 0.0;
  float pixel_maximum_ = -INFINITY;
  long long pixel_maximum_count_ = 0;
  Surface back_, rms_;
  // Per column u: its segment k (nodes k, k + 1) and the spline weights at its cell coordinate.
  std::vector<int> segment_;
  std::vector<float> w0_, w1_, w2_, w3_;
  // The columns of each segment, in order: segment_begin_[i] .. segment_begin_[i + 1] - 1 all
  // have segment segment_of_run_[i].
  std::vector<int> segment_begin_, segment_of_run_;
};

// Precondition: a non-empty image. NaN/inf pixels are ignored in the statistics. A cell with
// fewer than half its pixels valid takes its value from the surrounding cells.
BackgroundMap EstimateBackground(const Image& image, const BackgroundOptions& options = {});

}  // namespace skyreg
