// The ball's silhouette to a few hundredths of a pixel: a model of the pixels across the edge,
// fitted to the image (the last stage of core/ball_finder.h).
//
// Why a model: a pixel on the edge is the area-weighted mix of the background outside and the
// reflection just inside, and the reflection's last pixel crowds the whole neighbourhood of the
// hidden direction (0 to ~5 degrees for a 500 px ball). Any threshold on the profile (half-way
// in log or in linear light) therefore moves with the content, by 0.2 to 0.4 px; the model
// instead says what the content does there.
//
// The model, per angular sector j of the annulus r - inner .. r + outer around the circle:
//   outside (distance s past the edge):  o_j
//   inside  (depth s within the ball):   rho * o_j + k_j * sqrt(s) + m_j * s
// At the rim the mirror reflects the grazing ray, i.e. what the camera sees just past the ball,
// so the inside starts at rho times the outside (rho: the ball's reflectance at grazing angles,
// one unknown for the whole ball); the reflected direction moves away from the hidden one as
// sqrt(depth), so the content changes first as sqrt(s) (its gradient there) and then as s (its
// curvature). Each pixel is the box integral of that over its area (exact, for a straight edge
// across the pixel).
//
// Where it holds: the annulus reaches 0.01 r inside (1.5 to 5 px), the reflection's first ~16
// degrees from the hidden direction. Measured on the demo's fixtures (440 px ball; sky and sun,
// yaw 0 and 90, perspective, a real map, a 340 px ball): centre and radius within 0.05 px on
// the mosaic's green sites. The curvature term m_j is what got it there: without it the
// radius was 0.07-0.22 px off and the centre 0.08-0.2 (the inside's content bends within 16
// degrees; a shallower annulus, where sqrt(s) alone would do, has too few pixels). Its worst
// case, measured: a coarse map (2.8-degree texels) with the horizon through the hidden
// direction, whose bilinear texels ramp over the rim's first 0.13 px and then bend: 0.15 px
// (rays 0.26). On a 100 px ball the last pixel spans 16 degrees, the content outgrows the
// model and it does worse than the rays, so FindBall uses it from ~260 px up. It fits
// full-resolution RGB or single-channel images; a raw mosaic's green sites
// (EdgeFitOptions::green_parity); and bilinearly demosaiced images
// (EdgeFitOptions::demosaiced_cfa: each pixel the demosaic's mix of the mosaic's box samples
// around it; without it the demosaic's blur read as a ball 0.3 px bigger and 0.2 px off centre
// on the demo's merged frames, with it 0.03 px). A mosaic's luminance carries the CFA's
// pattern across the edge, which it does not model.
//
// A limit: the fit keeps the annulus of the circle it starts from (the rays' circle, within
// ~0.3 px); refitting on the annulus of its own answer until it stops moving was measured to
// drift (0.3 px on the yaw-90 fixture with the two-term model), so it is not done.
//
// Given the geometry (cx, cy, r) and rho, o_j, k_j and m_j are linear (solved per sector); the
// four nonlinear unknowns are fitted by Levenberg-Marquardt on the sector-normalised residuals.
#pragma once

#include <string>
#include <vector>

#include "core/image.h"

namespace vbl {

struct EdgeFitOptions {
  // The annulus fitted: inner_px inside the circle (0: as deep as the reflection's first ~16
  // degrees from the hidden direction, 0.01 r, between 1.5 and 5 px; measured on the demo
  // fixtures, 0.0075 r and 0.0125 r gave up to 0.08 px, 0.02 r 0.09) ...
  double inner_px = 0;
  double outer_px = 2.5;   // ... to outer_px outside it
  bool curvature = true;   // the inside's m_j * depth term (false: rho * o_j + k_j sqrt(depth) only)
  int sectors = 0;         // 0: one per ~24 px of circumference, 16 to 128
  int iterations = 12;
  // >= 0: `image` is a raw Bayer mosaic (one channel, black subtracted) and only its green sites,
  // (x + y) % 2 == green_parity, are fitted: each is a box-pixel sample of one colour, which
  // the model describes, where the mosaic's luminance mixes the CFA's colours across the edge.
  int green_parity = -1;
  // Not empty (e.g. "RGGB"): `image` is RGB demosaiced bilinearly from a mosaic of this pattern
  // (vbl-capture merge's ml), and each pixel is modelled as the demosaic's mix of the mosaic's
  // box samples around it: the interpolation blurs the edge by a pixel or two, which the
  // box-pixel model alone reads as a larger ball.
  std::string demosaiced_cfa;
};

struct EdgeFit {
  bool ok = false;
  double cx = 0, cy = 0, radius = 0;
  double rim_ratio = 0;  // rho: inside / outside at the rim
  double rms = 0;        // of the sector-normalised residuals
  int pixels = 0;
  std::string why;  // when !ok
};

// Refines the circle (cx, cy, radius), which should be within about a pixel; `image` is RGB
// (Rec. 709 luminance is fitted) or single-channel.
EdgeFit FitBallEdge(ImageView<const float> image, double cx, double cy, double radius,
                    const EdgeFitOptions& options = {});

}  // namespace vbl
