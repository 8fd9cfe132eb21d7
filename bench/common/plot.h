// A log-log line plot as a PNG (OpenCV drawing): error against time per method, the form of the
// paper's equal-time comparison. Points of one series are joined in the order given.
#pragma once

#include <string>
#include <vector>

namespace vbl::bench {

struct Series {
  std::string name;
  std::vector<double> x, y;  // > 0 (log axes); others are skipped
};

void WriteLogLogPlot(const std::string& path, const std::string& title, const std::string& x_label,
                     const std::string& y_label, const std::vector<Series>& series);

}  // namespace vbl::bench
