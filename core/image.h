// Interleaved images and non-owning views over them.
// A view is (pointer, size, channels, row stride in elements), so crops and rows of a bigger
// buffer are views too and hot loops never copy. Images own their pixels in a std::vector.
#pragma once

#include <cassert>
#include <cstddef>
#include <cstdint>
#include <type_traits>
#include <vector>

namespace vbl {

// Largest image a stage makes (a render, a map, a calibration's image): 2^27 pixels, e.g.
// 16384 x 8192, whose float RGB takes 1.5 GiB a buffer. Options and files that size an
// allocation are checked against it before anything is allocated.
inline constexpr std::int64_t kMaxImagePixels = std::int64_t(1) << 27;

template <class T>
class ImageView {
 public:
  ImageView() = default;
  ImageView(T* data, int width, int height, int channels, std::ptrdiff_t row_stride)
      : data_(data), width_(width), height_(height), channels_(channels), row_stride_(row_stride) {}
  ImageView(T* data, int width, int height, int channels)
      : ImageView(data, width, height, channels, std::ptrdiff_t(width) * channels) {}
  // A view of T converts to a view of const T.
  template <class U, class = std::enable_if_t<std::is_same_v<const U, T>>>
  ImageView(const ImageView<U>& other)  // NOLINT(google-explicit-constructor)
      : ImageView(other.data(), other.width(), other.height(), other.channels(),
                  other.row_stride()) {}

  T* data() const { return data_; }
  int width() const { return width_; }
  int height() const { return height_; }
  int channels() const { return channels_; }
  std::ptrdiff_t row_stride() const { return row_stride_; }
  bool empty() const { return width_ <= 0 || height_ <= 0; }
  std::size_t pixel_count() const { return std::size_t(width_) * std::size_t(height_); }

  T* Row(int y) const { return data_ + std::ptrdiff_t(y) * row_stride_; }
  T* Pixel(int x, int y) const { return Row(y) + std::ptrdiff_t(x) * channels_; }
  T& operator()(int x, int y, int c = 0) const {
    assert(x >= 0 && x < width_ && y >= 0 && y < height_ && c >= 0 && c < channels_);
    return Pixel(x, y)[c];
  }
  ImageView Crop(int x, int y, int width, int height) const {
    return ImageView(Pixel(x, y), width, height, channels_, row_stride_);
  }

 private:
  T* data_ = nullptr;
  int width_ = 0;
  int height_ = 0;
  int channels_ = 0;
  std::ptrdiff_t row_stride_ = 0;
};

template <class T>
class Image {
 public:
  Image() = default;
  Image(int width, int height, int channels, T fill = T())
      : width_(width), height_(height), channels_(channels),
        pixels_(std::size_t(width) * std::size_t(height) * std::size_t(channels), fill) {}

  int width() const { return width_; }
  int height() const { return height_; }
  int channels() const { return channels_; }
  bool empty() const { return pixels_.empty(); }
  std::size_t pixel_count() const { return std::size_t(width_) * std::size_t(height_); }

  T* data() { return pixels_.data(); }
  const T* data() const { return pixels_.data(); }
  std::vector<T>& pixels() { return pixels_; }
  const std::vector<T>& pixels() const { return pixels_; }

  ImageView<T> view() { return ImageView<T>(pixels_.data(), width_, height_, channels_); }
  ImageView<const T> view() const {
    return ImageView<const T>(pixels_.data(), width_, height_, channels_);
  }
  T& operator()(int x, int y, int c = 0) {
    return pixels_[(std::size_t(y) * width_ + x) * channels_ + c];
  }
  const T& operator()(int x, int y, int c = 0) const {
    return pixels_[(std::size_t(y) * width_ + x) * channels_ + c];
  }

 private:
  int width_ = 0;
  int height_ = 0;
  int channels_ = 0;
  std::vector<T> pixels_;
};

using ImageF = Image<float>;
using ImageU16 = Image<std::uint16_t>;
using ImageU32 = Image<std::uint32_t>;
using ViewF = ImageView<float>;
using ConstViewF = ImageView<const float>;

}  // namespace vbl
