#include "bench/common/plot.h"

#include <fmt/format.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <filesystem>

namespace vbl::bench {

void WriteLogLogPlot(const std::string& path, const std::string& title, const std::string& x_label,
                     const std::string& y_label, const std::vector<Series>& series) {
  const int w = 900, h = 600, left = 90, right = 190, top = 40, bottom = 60;
  cv::Mat img(h, w, CV_8UC3, cv::Scalar(255, 255, 255));
  double x0 = 1e300, x1 = -1e300, y0 = 1e300, y1 = -1e300;
  for (const Series& s : series)
    for (std::size_t i = 0; i < s.x.size(); ++i) {
      if (!(s.x[i] > 0) || !(s.y[i] > 0)) continue;
      x0 = std::min(x0, std::log10(s.x[i]));
      x1 = std::max(x1, std::log10(s.x[i]));
      y0 = std::min(y0, std::log10(s.y[i]));
      y1 = std::max(y1, std::log10(s.y[i]));
    }
  if (!(x1 >= x0)) x0 = 0, x1 = 1;
  if (!(y1 >= y0)) y0 = 0, y1 = 1;
  x0 = std::floor(x0), x1 = std::max(x0 + 1, std::ceil(x1));
  y0 = std::floor(y0), y1 = std::max(y0 + 1, std::ceil(y1));
  auto px = [&](double lx) { return int(left + (lx - x0) / (x1 - x0) * (w - left - right)); };
  auto py = [&](double ly) { return int(h - bottom - (ly - y0) / (y1 - y0) * (h - top - bottom)); };
  const cv::Scalar grey(200, 200, 200), black(0, 0, 0);
  for (double d = x0; d <= x1 + 1e-9; d += 1) {
    cv::line(img, {px(d), top}, {px(d), h - bottom}, grey);
    cv::putText(img, fmt::format("1e{:.0f}", d), {px(d) - 18, h - bottom + 20}, cv::FONT_HERSHEY_SIMPLEX, 0.45, black);
  }
  for (double d = y0; d <= y1 + 1e-9; d += 1) {
    cv::line(img, {left, py(d)}, {w - right, py(d)}, grey);
    cv::putText(img, fmt::format("1e{:.0f}", d), {left - 50, py(d) + 5}, cv::FONT_HERSHEY_SIMPLEX, 0.45, black);
  }
  cv::rectangle(img, {left, top}, {w - right, h - bottom}, black);
  cv::putText(img, title, {left, top - 15}, cv::FONT_HERSHEY_SIMPLEX, 0.55, black);
  cv::putText(img, x_label, {(left + w - right) / 2 - 60, h - 15}, cv::FONT_HERSHEY_SIMPLEX, 0.5, black);
  cv::putText(img, y_label, {5, top - 15}, cv::FONT_HERSHEY_SIMPLEX, 0.5, black);
  const cv::Scalar colours[] = {{200, 60, 20}, {30, 140, 30}, {20, 20, 200}, {160, 30, 160},
                                {20, 150, 200}, {90, 90, 90}, {0, 100, 255}, {120, 60, 0}};
  for (std::size_t k = 0; k < series.size(); ++k) {
    const cv::Scalar c = colours[k % std::size(colours)];
    const Series& s = series[k];
    cv::Point last(-1, -1);
    for (std::size_t i = 0; i < s.x.size(); ++i) {
      if (!(s.x[i] > 0) || !(s.y[i] > 0)) continue;
      const cv::Point p(px(std::log10(s.x[i])), py(std::log10(s.y[i])));
      cv::circle(img, p, 4, c, cv::FILLED, cv::LINE_AA);
      if (last.x >= 0) cv::line(img, last, p, c, 2, cv::LINE_AA);
      last = p;
    }
    const int ly = top + 20 + int(k) * 22;
    cv::line(img, {w - right + 15, ly - 4}, {w - right + 40, ly - 4}, c, 2, cv::LINE_AA);
    cv::putText(img, s.name, {w - right + 48, ly}, cv::FONT_HERSHEY_SIMPLEX, 0.5, black);
  }
  std::filesystem::create_directories(std::filesystem::path(path).parent_path());
  cv::imwrite(path, img);
}

}  // namespace vbl::bench
