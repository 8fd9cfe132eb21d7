#include "calibrate/plate_camera_fit.h"

#include <fmt/format.h>
#include <opencv2/calib3d.hpp>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <cmath>

#include "calibrate/chessboard.h"
#include "core/error.h"
#include "core/math.h"
#include "core/exr_read.h"
#include "core/sequence.h"

namespace vbl::calibrate {
namespace {

cv::Mat ReadGrey(const std::string& path, int* width, int* height, std::vector<float>* rgb, int* channels) {
  ExrReadOptions o;
  o.check_header = [&](const ExrPartInfo& p) {
    if (!p.HasChannel("R") || !p.HasChannel("G") || !p.HasChannel("B")) Fail("{}: not an RGB image", path);
  };
  const ExrImage img = ReadExr(path, o);
  *width = img.pixels.width();
  *height = img.pixels.height();
  *channels = img.pixels.channels();
  rgb->assign(img.pixels.pixels().begin(), img.pixels.pixels().end());
  return GreyForDetection(rgb->data(), *width, *height, *channels);
}

// OpenCV's camera (x right, y down, looking along +z) from ours (looking along -z, y up).
const cv::Matx33d kFlipYZ(1, 0, 0, 0, -1, 0, 0, 0, -1);

double BilinearGrey(const cv::Mat& g, cv::Point2d p) {
  const int x0 = int(std::floor(p.x)), y0 = int(std::floor(p.y));
  if (x0 < 0 || y0 < 0 || x0 + 1 >= g.cols || y0 + 1 >= g.rows) return -1;
  const double fx = p.x - x0, fy = p.y - y0;
  return (1 - fx) * (1 - fy) * g.at<float>(y0, x0) + fx * (1 - fy) * g.at<float>(y0, x0 + 1) +
         (1 - fx) * fy * g.at<float>(y0 + 1, x0) + fx * fy * g.at<float>(y0 + 1, x0 + 1);
}

}  // namespace

nlohmann::json FitGroundPose(const float* rgb, int channels, const PlateOptions& o, const std::string& what,
                             CameraCalibration* camera) {
  const cv::Mat gray = GreyForDetection(rgb, camera->width, camera->height, channels);
  const auto found = DetectChessboard(gray, o.chart_cols, o.chart_rows);
  if (!found) Fail("{}: the ground chart ({}x{} inner corners) was not found", what, o.chart_cols, o.chart_rows);
  const CameraCalibration c = camera->Resolved();
  const cv::Matx33d k(c.fx, 0, c.cx, 0, c.fy, c.cy, 0, 0, 1);
  const std::vector<double> dist(c.distortion, c.distortion + 5);
  const double s = o.chart_square_m;
  // OpenCV may number the corners from any end of either axis; each numbering is a candidate.
  // A mirrored one puts the camera below the ground; of the two left, the black square outside
  // the first corner decides.
  struct Candidate {
    cv::Vec3d rvec, tvec;
    double rms = 0, dark = 0;
    int dropped = 0;
  };
  std::vector<Candidate> kept;
  for (int flip = 0; flip < 4; ++flip) {
    std::vector<cv::Point3d> object;
    std::vector<cv::Point2d> image;
    for (int r = 0; r < o.chart_rows; ++r)
      for (int col = 0; col < o.chart_cols; ++col) {
        const int rr = (flip & 2) ? o.chart_rows - 1 - r : r, cc = (flip & 1) ? o.chart_cols - 1 - col : col;
        object.emplace_back(cc * s, 0.0, rr * s);
        image.push_back((*found)[std::size_t(r * o.chart_cols + col)]);
      }
    Candidate cand;
    if (!cv::solvePnP(object, image, k, dist, cand.rvec, cand.tvec, false, cv::SOLVEPNP_IPPE)) continue;
    cv::solvePnPRefineLM(object, image, k, dist, cand.rvec, cand.tvec);
    cv::Matx33d rot;
    cv::Rodrigues(cand.rvec, rot);
    const cv::Vec3d centre = -(rot.t() * cand.tvec);
    if (centre[1] <= 0) continue;  // below the chart: a mirrored numbering
    // A corner the detector misplaced (far squares a few pixels tall: a few px off, measured)
    // stands out of the others' fit: dropped while one is beyond 4x the median and 0.5 px, up
    // to a quarter of them, and the pose refitted.
    for (;;) {
      std::vector<cv::Point2d> back;
      cv::projectPoints(object, cand.rvec, cand.tvec, k, dist, back);
      std::vector<double> res(back.size());
      double ss = 0;
      for (std::size_t i = 0; i < back.size(); ++i) {
        res[i] = std::hypot(back[i].x - image[i].x, back[i].y - image[i].y);
        ss += res[i] * res[i];
      }
      cand.rms = std::sqrt(ss / double(back.size()));
      std::vector<double> sorted = res;
      std::nth_element(sorted.begin(), sorted.begin() + sorted.size() / 2, sorted.end());
      const double median = sorted[sorted.size() / 2];
      const std::size_t worst = std::size_t(std::max_element(res.begin(), res.end()) - res.begin());
      if (res[worst] <= std::max(4 * median, 0.5) || 4 * (cand.dropped + 1) > o.chart_cols * o.chart_rows) break;
      object.erase(object.begin() + long(worst));
      image.erase(image.begin() + long(worst));
      ++cand.dropped;
      cv::solvePnPRefineLM(object, image, k, dist, cand.rvec, cand.tvec);
    }
    const std::vector<cv::Point3d> outer = {{-0.5 * s, 0, -0.5 * s},
                                            {(o.chart_cols - 0.5) * s, 0, (o.chart_rows - 0.5) * s}};
    std::vector<cv::Point2d> q;
    cv::projectPoints(outer, cand.rvec, cand.tvec, k, dist, q);
    cand.dark = BilinearGrey(gray, q[0]) - BilinearGrey(gray, q[1]);  // < 0: the first is darker
    kept.push_back(cand);
  }
  if (kept.empty()) Fail("{}: the ground chart's pose did not solve (the corners are degenerate)", what);
  const auto best = std::min_element(kept.begin(), kept.end(), [](const Candidate& a, const Candidate& b) { return a.dark < b.dark; });
  if (best->dark > -0.1) {
    Fail("{}: the ground chart's orientation is not seen (the square outside its first corner should be black, "
         "the one outside its last white; is it {}x{} with one count odd?)",
         what, o.chart_cols, o.chart_rows);
  }
  cv::Matx33d rot;
  cv::Rodrigues(best->rvec, rot);
  const cv::Vec3d centre = -(rot.t() * best->tvec);
  // Viewing angle at the chart's centre.
  const cv::Vec3d mid(0.5 * (o.chart_cols - 1) * s, 0, 0.5 * (o.chart_rows - 1) * s);
  const cv::Vec3d sight = centre - mid;
  const double angle = std::acos(std::clamp(sight[1] / cv::norm(sight), -1.0, 1.0)) * 180 / kPi;
  if (angle > o.max_viewing_angle_deg) {
    Fail("{}: the ground chart is seen edge-on ({:.1f} deg from its normal, more than {}): its pose is ill-conditioned; "
         "lay it nearer the camera or raise the camera",
         what, angle, o.max_viewing_angle_deg);
  }
  // A right lens and chart fit to a few tenths of a pixel (a chart a few pixels tall, at a
  // grazing angle, to about one); beyond 2 px the lens or the chart's numbers are wrong.
  if (best->rms > 2.0) Fail("{}: the ground chart's corners fit the pose with {:.2f} px RMS (more than 2 px): a wrong lens or chart", what, best->rms);
  if (best->rms > 0.5) spdlog::warn("{}: the ground chart's corners fit the pose with {:.2f} px RMS: the pose is rough", what, best->rms);
  const cv::Matx33d c2w = rot.t() * kFlipYZ;
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) camera->camera_to_world.m[i][j] = c2w(i, j);
    camera->position_m[i] = centre[i];
  }
  if (best->dropped > 0) spdlog::warn("{}: {} of the ground chart's corners stood out of the pose's fit and were left out", what, best->dropped);
  return {{"ground_chart_rms_px", best->rms},
          {"ground_chart_corners_left_out", best->dropped},
          {"ground_chart_viewing_angle_deg", angle}};
}

nlohmann::json RunPlate(const PlateOptions& o, const std::string& camera_out) {
  if (!(o.chart_square_m > 0)) Fail("the ground chart's square size is required (--chart-square-m; the world's scale)");
  const SequencePattern views = SequencePattern::Parse(o.views);
  const std::vector<int> frames = views.FramesOnDisk();
  if (frames.empty()) Fail("{}: no checkerboard views on disk", o.views);
  std::vector<std::vector<cv::Point3f>> object_points;
  std::vector<std::vector<cv::Point2f>> image_points;
  std::vector<std::string> used, missed;
  int width = 0, height = 0;
  std::vector<cv::Point3f> board;
  for (int r = 0; r < o.view_rows; ++r)
    for (int c = 0; c < o.view_cols; ++c) board.emplace_back(float(c), float(r), 0.0f);  // in squares
  for (int f : frames) {
    const std::string path = views.PathFor(f);
    int w, h, ch;
    std::vector<float> rgb;
    const cv::Mat gray = ReadGrey(path, &w, &h, &rgb, &ch);
    if (width == 0) {
      width = w;
      height = h;
    } else if (w != width || h != height) {
      Fail("{}: frame {}: {}x{}, but the views before it are {}x{}", path, f, w, h, width, height);
    }
    const auto found = DetectChessboard(gray, o.view_cols, o.view_rows);
    if (!found) {
      spdlog::warn("{}: frame {}: checkerboard of {}x{} inner corners not found; view left out", path, f, o.view_cols,
                   o.view_rows);
      missed.push_back(path);
      continue;
    }
    object_points.push_back(board);
    image_points.push_back(*found);
    used.push_back(path);
  }
  if (int(used.size()) < o.min_views) {
    Fail("{}: the board was found in {} of {} views; the lens needs at least {}", o.views, used.size(), frames.size(),
         o.min_views);
  }
  cv::Mat k, dist, std_intrinsics, std_extrinsics, per_view;
  std::vector<cv::Mat> rvecs, tvecs;
  const int flags = o.fit_k3 ? 0 : cv::CALIB_FIX_K3;
  const double rms = cv::calibrateCamera(object_points, image_points, cv::Size(width, height), k, dist, rvecs, tvecs,
                                         std_intrinsics, std_extrinsics, per_view, flags,
                                         cv::TermCriteria(cv::TermCriteria::COUNT + cv::TermCriteria::EPS, 200, 1e-12));
  CameraCalibration cam;
  cam.width = width;
  cam.height = height;
  cam.fx = k.at<double>(0, 0);
  cam.fy = k.at<double>(1, 1);
  cam.cx = k.at<double>(0, 2);
  cam.cy = k.at<double>(1, 2);
  for (int i = 0; i < 5; ++i) cam.distortion[i] = dist.at<double>(i);
  nlohmann::json per = nlohmann::json::object();
  for (std::size_t i = 0; i < used.size(); ++i) per[used[i]] = per_view.at<double>(int(i));
  nlohmann::json report = {{"views_used", used.size()},
                           {"views_left_out", missed},
                           {"reprojection_rms_px", rms},
                           {"per_view_rms_px", per},
                           {"std_fx_fy_cx_cy_px", {std_intrinsics.at<double>(0), std_intrinsics.at<double>(1),
                                                   std_intrinsics.at<double>(2), std_intrinsics.at<double>(3)}}};
  spdlog::info("plate lens from {} views: fx {:.3f} fy {:.3f} cx {:.3f} cy {:.3f}, k {:.5f} {:.5f} {:.5f} {:.5f} {:.5f}; "
               "reprojection RMS {:.3f} px",
               used.size(), cam.fx, cam.fy, cam.cx, cam.cy, cam.distortion[0], cam.distortion[1], cam.distortion[2],
               cam.distortion[3], cam.distortion[4], rms);
  int w, h, ch;
  std::vector<float> rgb;
  ReadGrey(o.ground, &w, &h, &rgb, &ch);
  if (w != width || h != height) Fail("{}: {}x{}, but the views are {}x{}", o.ground, w, h, width, height);
  report.update(FitGroundPose(rgb.data(), ch, o, o.ground, &cam));
  report["height_above_ground_m"] = cam.position_m[1];
  SaveCameraCalibration(camera_out, cam, report);
  return report;
}

}  // namespace vbl::calibrate
