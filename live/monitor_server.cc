#include "live/monitor_server.h"

#include <httplib.h>
#include <spdlog/spdlog.h>

#include <cmath>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <thread>

#include "core/error.h"
#include "core/image_io.h"
#include "live/monitor_page.h"

namespace vbl::live {
namespace {

// Display codes (RGB) -> JPEG, at most `max_width` wide.
std::string EncodeJpeg(cv::Mat rgb, int max_width) {
  if (rgb.empty()) return {};
  if (rgb.cols > max_width) {
    cv::Mat small;
    cv::resize(rgb, small, cv::Size(max_width, std::max(1, rgb.rows * max_width / rgb.cols)), 0, 0, cv::INTER_AREA);
    rgb = small;
  }
  cv::Mat bgr;
  cv::cvtColor(rgb, bgr, cv::COLOR_RGB2BGR);
  std::vector<unsigned char> bytes;
  cv::imencode(".jpg", bgr, bytes, {cv::IMWRITE_JPEG_QUALITY, 85});
  return std::string(bytes.begin(), bytes.end());
}

cv::Mat DisplayMat(const ImageF& image, float exposure = 1.0f) {
  if (image.empty()) return {};
  int channels = 0;
  std::vector<unsigned char> codes = DisplayCodes(image.view(), exposure, &channels);
  cv::Mat m(image.height(), image.width(), CV_8UC(channels), codes.data());
  cv::Mat rgb;
  if (channels == 1) cv::cvtColor(m, rgb, cv::COLOR_GRAY2RGB);
  else if (channels == 4) cv::cvtColor(m, rgb, cv::COLOR_RGBA2RGB);
  else rgb = m.clone();
  return rgb;
}

bool Loopback(const std::string& address) { return address == "127.0.0.1" || address == "localhost" || address == "::1"; }

}  // namespace

std::string CompositeJpeg(const LiveImages& images) { return EncodeJpeg(DisplayMat(images.composite), 1280); }

std::string ProbeJpeg(const LiveImages& images) {
  if (images.probe.empty()) return {};
  // The probe holds electrons: exposed so that its median is mid-grey on the display.
  std::vector<float> lum;
  for (int y = 0; y < images.probe.height(); y += 4)
    for (int x = 0; x < images.probe.width(); x += 4) lum.push_back(images.probe(x, y, 1));
  std::nth_element(lum.begin(), lum.begin() + lum.size() / 2, lum.end());
  const float median = lum.empty() ? 1.0f : lum[lum.size() / 2];
  cv::Mat rgb = DisplayMat(images.probe, median > 0 ? 0.18f / median : 1.0f);
  cv::circle(rgb, cv::Point2d(images.ball_cx, images.ball_cy), int(std::lround(images.ball_radius)), cv::Scalar(255, 64, 64),
             std::max(1, rgb.cols / 256), cv::LINE_AA);
  return EncodeJpeg(rgb, 512);
}

std::string MapJpeg(const LiveImages& images) {
  const ImageF& map = images.map;
  if (map.empty()) return {};
  // Exposure in stops from 18% grey, -8 .. +8 across the colour map (clipping shows red).
  cv::Mat stops(map.height(), map.width(), CV_8UC1);
  for (int y = 0; y < map.height(); ++y)
    for (int x = 0; x < map.width(); ++x) {
      const float* p = map.view().Pixel(x, y);
      const float l = 0.2126f * p[0] + 0.7152f * p[1] + 0.0722f * p[2];
      const float ev = l > 0 ? std::log2(l / 0.18f) : -8.0f;
      stops.at<unsigned char>(y, x) = static_cast<unsigned char>(std::clamp((ev + 8.0f) / 16.0f, 0.0f, 1.0f) * 255.0f + 0.5f);
    }
  cv::Mat bgr, rgb;
  cv::applyColorMap(stops, bgr, cv::COLORMAP_TURBO);
  cv::cvtColor(bgr, rgb, cv::COLOR_BGR2RGB);
  return EncodeJpeg(rgb, 1024);
}

struct MonitorServer::Impl {
  LiveChain& chain;
  MonitorOptions o;
  httplib::Server server;
  std::thread thread;
  explicit Impl(LiveChain& c, MonitorOptions options) : chain(c), o(std::move(options)) {}
};

MonitorServer::MonitorServer(LiveChain& chain, const MonitorOptions& o) : impl_(std::make_unique<Impl>(chain, o)) {
  if (!Loopback(o.listen) && o.token.empty()) {
    Fail("--listen {}: the monitor is reachable beyond this machine; give --token so that only those who have it see it", o.listen);
  }
  httplib::Server& s = impl_->server;
  const std::string token = o.token;
  s.set_pre_routing_handler([token](const httplib::Request& req, httplib::Response& res) {
    if (token.empty()) return httplib::Server::HandlerResponse::Unhandled;
    if (req.get_param_value("token") == token || req.get_header_value("Authorization") == "Bearer " + token) {
      return httplib::Server::HandlerResponse::Unhandled;
    }
    res.status = 401;
    res.set_content("vbl live: a token is required (?token=... or Authorization: Bearer ...)\n", "text/plain");
    return httplib::Server::HandlerResponse::Handled;
  });
  LiveChain* c = &chain;
  s.Get("/", [](const httplib::Request&, httplib::Response& res) { res.set_content(kMonitorPage, "text/html; charset=utf-8"); });
  s.Get("/api/stats", [c](const httplib::Request&, httplib::Response& res) {
    res.set_header("Cache-Control", "no-store");
    res.set_content(c->stats().Json().dump(), "application/json");
  });
  auto image = [c](std::string (*encode)(const LiveImages&)) {
    return [c, encode](const httplib::Request&, httplib::Response& res) {
      const std::string jpeg = encode(c->Images());
      res.set_header("Cache-Control", "no-store");
      if (jpeg.empty()) {
        res.status = 503;
        res.set_content("no frame yet\n", "text/plain");
        return;
      }
      res.set_content(jpeg, "image/jpeg");
    };
  };
  s.Get("/composite.jpg", image(&CompositeJpeg));
  s.Get("/probe.jpg", image(&ProbeJpeg));
  s.Get("/map.jpg", image(&MapJpeg));
}

MonitorServer::~MonitorServer() { Stop(); }

int MonitorServer::Start() {
  Impl& m = *impl_;
  const int port = m.o.port == 0 ? m.server.bind_to_any_port(m.o.listen) : (m.server.bind_to_port(m.o.listen, m.o.port) ? m.o.port : -1);
  if (port < 0) Fail("cannot serve the monitor on {}:{} (in use, or not an address of this machine)", m.o.listen, m.o.port);
  m.thread = std::thread([&m] { m.server.listen_after_bind(); });
  spdlog::info("monitor: http://{}:{}/{}", m.o.listen, port, m.o.token.empty() ? "" : "?token=...");
  return port;
}

void MonitorServer::Stop() {
  if (!impl_) return;
  impl_->server.stop();
  if (impl_->thread.joinable()) impl_->thread.join();
}

}  // namespace vbl::live
