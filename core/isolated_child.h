// Running a parser that may crash on a damaged file (assimp: it runs its post-processing on
// unvalidated data and asserts inside its triangulation) in a child process: the child does the
// work and sends back bytes through a pipe; a child that crashes, runs out of its memory ceiling
// or its time is one line naming the file, never the caller's death. The mesh importer
// (render/mesh_import.h) and the camera-track importer (core/camera_track.h) use it.
#pragma once

#include <cstdint>
#include <cstring>
#include <functional>
#include <string>

namespace vbl {

struct ChildLimits {
  // The child is killed past this; 0: 5 s + 2 s per MiB of the file.
  double seconds = 0;
  // Its address space beyond the parent's; 0: max(2 GiB, 64 x the file), at most 16 GiB.
  std::uint64_t memory_bytes = 0;
};

// Runs `work(&payload)` in a child; its return is the error text (empty: success). Returns the
// payload; throws vbl::Error "<path>: ..." when the child failed, crashed, or overran its limits.
// `what` names the worker in those lines ("mesh importer").
std::string RunInChild(const std::string& path, const std::string& what, const ChildLimits& limits,
                       const std::function<std::string(std::string* payload)>& work);

// Reading back what a child sent: fixed-size values in order.
class ByteReader {
 public:
  explicit ByteReader(const std::string& bytes) : bytes_(bytes) {}
  template <class T>
  bool Take(T* v, std::size_t count = 1) {
    const std::size_t n = sizeof(T) * count;
    if (n == 0) return true;  // an empty array's data() may be null: memcpy must not see it
    if (bytes_.size() - at_ < n) return false;
    std::memcpy(v, bytes_.data() + at_, n);
    at_ += n;
    return true;
  }
  std::size_t left() const { return bytes_.size() - at_; }

 private:
  const std::string& bytes_;
  std::size_t at_ = 0;
};

template <class T>
void AppendBytes(std::string* out, const T* v, std::size_t count = 1) {
  out->append(reinterpret_cast<const char*>(v), sizeof(T) * count);
}

}  // namespace vbl
