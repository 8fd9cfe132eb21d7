#include "render/mesh_import.h"

#include <assimp/postprocess.h>
#include <assimp/scene.h>
#include <assimp/Importer.hpp>
#include <fmt/format.h>
#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>

#include "core/error.h"

namespace vbl::render {
namespace {

// The child's message to the parent: a status word, then either the mesh or an error text.
constexpr std::uint32_t kOk = 0x4d455348, kFailed = 0x4641494c;  // "MESH", "FAIL"

bool WriteAll(int fd, const void* data, std::size_t n) {
  const char* p = static_cast<const char*>(data);
  while (n > 0) {
    const ssize_t w = ::write(fd, p, n);
    if (w < 0 && errno == EINTR) continue;
    if (w <= 0) return false;
    p += w;
    n -= std::size_t(w);
  }
  return true;
}

// In the child: import, validate, flatten. Returns the error text, empty on success.
std::string ImportInChild(const std::string& path, ImportedMesh* out) {
  Assimp::Importer importer;
  const aiScene* s = importer.ReadFile(path, aiProcess_ValidateDataStructure | aiProcess_Triangulate |
                                                 aiProcess_JoinIdenticalVertices | aiProcess_GenSmoothNormals |
                                                 aiProcess_PreTransformVertices);
  if (!s) return fmt::format("cannot read a mesh: {}", importer.GetErrorString());
  if (!s->HasMeshes()) return "the file holds no mesh";
  for (unsigned k = 0; k < s->mNumMeshes; ++k) {
    const aiMesh* a = s->mMeshes[k];
    if (!a->mVertices) return fmt::format("mesh {} has no vertex positions", k);
    const std::uint32_t base = std::uint32_t(out->positions.size() / 3);
    for (unsigned i = 0; i < a->mNumVertices; ++i) {
      out->positions.insert(out->positions.end(), {a->mVertices[i].x, a->mVertices[i].y, a->mVertices[i].z});
      if (a->HasNormals()) {
        out->normals.insert(out->normals.end(), {a->mNormals[i].x, a->mNormals[i].y, a->mNormals[i].z});
      } else {
        out->normals.insert(out->normals.end(), {0.0f, 1.0f, 0.0f});
      }
    }
    for (unsigned f = 0; f < a->mNumFaces; ++f) {
      const aiFace& face = a->mFaces[f];
      if (face.mNumIndices != 3) continue;  // points and lines
      for (int c = 0; c < 3; ++c) {
        if (face.mIndices[c] >= a->mNumVertices) {
          return fmt::format("mesh {} face {}: vertex index {} is out of range ({} vertices)", k, f, face.mIndices[c],
                             a->mNumVertices);
        }
        out->indices.push_back(base + face.mIndices[c]);
      }
    }
  }
  return {};
}

[[noreturn]] void RunChild(const std::string& path, int fd, std::uint64_t memory_ceiling) {
  rlimit as{memory_ceiling, memory_ceiling};
  setrlimit(RLIMIT_AS, &as);
  // The default action for a crash: a handler inherited from the parent (libFuzzer's, a
  // sanitizer's) would report the child's crash as the parent's.
  for (const int sig : {SIGSEGV, SIGABRT, SIGBUS, SIGFPE, SIGILL}) ::signal(sig, SIG_DFL);
  // Assimp prints its assertion failures itself; the parent says what happened, in one line.
  if (const int null = ::open("/dev/null", O_WRONLY); null >= 0) ::dup2(null, STDERR_FILENO);
  ImportedMesh m;
  std::string why;
  try {
    why = ImportInChild(path, &m);
  } catch (const std::bad_alloc&) {
    why = fmt::format("importing it needs more than the {} MiB it may take", memory_ceiling >> 20);
  } catch (const std::exception& e) {
    why = fmt::format("cannot read a mesh: {}", e.what());
  }
  bool ok;
  if (why.empty()) {
    const std::uint64_t nv = m.positions.size(), ni = m.indices.size();
    ok = WriteAll(fd, &kOk, 4) && WriteAll(fd, &nv, 8) && WriteAll(fd, &ni, 8) &&
         WriteAll(fd, m.positions.data(), nv * 4) && WriteAll(fd, m.normals.data(), nv * 4) &&
         WriteAll(fd, m.indices.data(), ni * 4);
  } else {
    const std::uint64_t n = why.size();
    ok = WriteAll(fd, &kFailed, 4) && WriteAll(fd, &n, 8) && WriteAll(fd, why.data(), n);
  }
  ::_exit(ok ? 0 : 3);
}

// The parent's address space now (bytes), from /proc/self/statm.
std::uint64_t OwnAddressSpace() {
  std::ifstream statm("/proc/self/statm");
  std::uint64_t pages = 0;
  statm >> pages;
  return pages * std::uint64_t(::sysconf(_SC_PAGESIZE));
}

class Reader {
 public:
  Reader(const std::string& bytes) : bytes_(bytes) {}
  template <class T>
  bool Take(T* v, std::size_t count = 1) {
    const std::size_t n = sizeof(T) * count;
    if (n == 0) return true;  // an empty array's data() may be null: memcpy must not see it
    if (bytes_.size() - at_ < n) return false;
    std::memcpy(v, bytes_.data() + at_, n);
    at_ += n;
    return true;
  }

 private:
  const std::string& bytes_;
  std::size_t at_ = 0;
};

}  // namespace

ImportedMesh ImportMesh(const std::string& path, const MeshImportLimits& limits) {
  std::error_code ec;
  const std::uint64_t file_size = std::filesystem::file_size(path, ec);
  if (ec) Fail("{}: no such mesh file", path);
  std::uint64_t budget = limits.memory_bytes;
  if (budget == 0) budget = std::min<std::uint64_t>(std::max<std::uint64_t>(2ull << 30, 64 * file_size), 16ull << 30);
  const std::uint64_t ceiling = OwnAddressSpace() + budget;
  const double seconds = limits.seconds > 0 ? limits.seconds : 5.0 + 2.0 * double(file_size) / double(1 << 20);

  int fds[2];
  if (::pipe2(fds, O_CLOEXEC) != 0) Fail("{}: cannot make a pipe for the mesh importer: {}", path, std::strerror(errno));
  const pid_t pid = ::fork();
  if (pid < 0) {
    ::close(fds[0]);
    ::close(fds[1]);
    Fail("{}: cannot start the mesh importer: {}", path, std::strerror(errno));
  }
  if (pid == 0) {
    ::close(fds[0]);
    RunChild(path, fds[1], ceiling);
  }
  ::close(fds[1]);
  // Read until the child closes its end (or the time is up): a full pipe would block it.
  std::string bytes;
  char buf[1 << 16];
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
  bool timed_out = false;
  for (;;) {
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - std::chrono::steady_clock::now());
    if (left.count() <= 0) {
      timed_out = true;
      break;
    }
    pollfd p{fds[0], POLLIN, 0};
    const int r = ::poll(&p, 1, int(std::min<std::int64_t>(left.count(), 1000)));
    if (r < 0 && errno == EINTR) continue;
    if (r <= 0) continue;
    const ssize_t n = ::read(fds[0], buf, sizeof buf);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) break;
    bytes.append(buf, std::size_t(n));
  }
  ::close(fds[0]);
  if (timed_out) ::kill(pid, SIGKILL);
  int status = 0;
  while (::waitpid(pid, &status, 0) < 0 && errno == EINTR) {
  }
  if (timed_out) Fail("{}: the mesh importer (assimp) took more than {:.3g} s; stopped (a damaged file?)", path, seconds);
  if (WIFSIGNALED(status)) {
    Fail("{}: the mesh importer (assimp) crashed on this file ({}): it is damaged or of a kind assimp cannot read", path,
         ::strsignal(WTERMSIG(status)));
  }

  Reader in(bytes);
  std::uint32_t tag = 0;
  if (!in.Take(&tag)) Fail("{}: the mesh importer ended without an answer (exit {})", path, WEXITSTATUS(status));
  if (tag == kFailed) {
    std::uint64_t n = 0;
    std::string why;
    if (in.Take(&n) && n < bytes.size()) {
      why.resize(n);
      in.Take(why.data(), n);
    }
    Fail("{}: {}", path, why.empty() ? "the mesh importer failed" : why);
  }
  ImportedMesh m;
  std::uint64_t nv = 0, ni = 0;
  if (tag != kOk || !in.Take(&nv) || !in.Take(&ni) || nv > bytes.size() || ni > bytes.size()) {
    Fail("{}: the mesh importer's answer is garbled", path);
  }
  m.positions.resize(nv);
  m.normals.resize(nv);
  m.indices.resize(ni);
  if (!in.Take(m.positions.data(), nv) || !in.Take(m.normals.data(), nv) || !in.Take(m.indices.data(), ni)) {
    Fail("{}: the mesh importer's answer is cut short", path);
  }
  return m;
}

}  // namespace vbl::render
