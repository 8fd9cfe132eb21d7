// Finding the mirror ball in an image, sub-pixel: calibrate (the reference position, on a raw
// mosaic's luminance: rays only) and preprocess (stabilisation, on the merged RGB probe) use it.
//
// From the calibrated (or last) circle, `rays` radial profiles of log-luminance are sampled across
// the expected edge (+-search_px, quarter-pixel steps); each finds its strongest step, then the
// point where the profile crosses the middle of the silhouette's jump (background B outside,
// reflectance x B just inside). A circle is fitted to those edge points (algebraic fit, then
// Gauss-Newton on the geometric distance), rejecting points beyond 3 robust sigmas, twice.
// The ball's reflectance (< 1) makes its rim darker than the background it reflects, which is
// what gives the edge; a ray without a clear step is left out. That circle (biased by the rim's
// content by 0.2-0.4 px) then starts the edge-model fit of core/ball_edge_fit.h on balls where
// that model holds (radius >= ~260 px), which gives the answer unless it fails (no contrast, too
// few pixels), when the rays' circle is kept.
#pragma once

#include <string>
#include <vector>

#include "core/ball_edge_fit.h"
#include "core/image.h"
#include "core/mirror_ball.h"

namespace vbl {

struct TrackerOptions {
  int rays = 360;
  double search_px = 10;      // how far the edge may be from the initial circle
  double min_step = 0.05;     // smallest log-luminance step per pixel that counts as an edge
  double min_fraction = 0.3;  // of rays that must find an edge
  double flat_inside = 0.1;   // largest log-luminance change 1.5-3 px inside a usable edge (0: off)
  // > 0: each ray's edge is its first departure from the background by more than this (in
  // log-luminance), scanning inward — past the ball the camera sees a smooth background, and at
  // the rim the reflection starts at the reflectance times it, whatever the rim reflects
  // beyond, so no ray needs a flat inside (real rims: trees, buildings, sky gradients up to the
  // silhouette). 0: the strongest step with a flat inside (the first tracker).
  double departure = 0.1;
  double prior_px = 2;  // the departure scan starts 3 of these outside the expected edge
  bool edge_model = true;     // refine with the edge model (ball_edge_fit.h) ...
  double edge_model_min_radius_px = 260;  // ... on balls this large (where it holds)
  // Not empty ("RGGB", ...): the probe was demosaiced bilinearly from a mosaic of this pattern
  // (the merge's ml method says so in the frame's vbl:demosaic); the edge model then models the
  // demosaic's taps (measured on the demo's merged frames: 0.15-0.3 px -> 0.03).
  std::string demosaiced_cfa;
};

struct BallFit {
  bool found = false;
  double cx = 0, cy = 0, radius = 0;
  int edge_points = 0;  // used in the final fit
  int rays_found = 0;   // rays whose edge (by either rule) lies on the fitted circle
  double rms_px = 0;    // of their geometric residuals
  bool edge_model = false;  // the answer is the edge model's
  double rim_ratio = 0;     // its inside / outside ratio at the rim
  std::string why;      // when not found
};

BallFit FindBall(ImageView<const float> probe, const MirrorBall& initial,
                 const TrackerOptions& options = {});

struct TrackPoint {
  int frame = 0;
  BallFit fit;
  double cx = 0, cy = 0;  // the centre used: the fit, or the repair of an outlier / a miss
  std::string status;     // "tracked", "outlier", "held", "interpolated"
};

// Outlier rejection over time: a centre further than max(outlier_px, 6 robust sigmas) from the
// median of its neighbours (window frames either side), or a frame where the ball was not found,
// is replaced by linear interpolation between the nearest good frames either side within the
// window (held from the nearest good one where only one side has one).
void RepairTrack(std::vector<TrackPoint>& track, int window = 2, double outlier_px = 1.5);

}  // namespace vbl
