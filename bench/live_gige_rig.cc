#include "bench/live_gige_rig.h"

#include <fcntl.h>
#include <fmt/format.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <thread>

#include "core/error.h"

namespace fs = std::filesystem;

namespace vbl::bench {
namespace {

// Starts `argv` with stdout and stderr to `log`.
pid_t Spawn(const std::vector<std::string>& args, const std::string& log) {
  const pid_t pid = fork();
  if (pid < 0) Fail("cannot start {}", args[0]);
  if (pid == 0) {
    const int fd = open(log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    if (fd >= 0) dup2(fd, 1), dup2(fd, 2);
    std::vector<char*> v;
    for (const std::string& a : args) v.push_back(const_cast<char*>(a.c_str()));
    v.push_back(nullptr);
    execv(v[0], v.data());
    _exit(127);
  }
  return pid;
}

std::string Slurp(const std::string& path) {
  std::ifstream in(path);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

}  // namespace

bool EnterNetworkNamespace(int argc, char** argv) {
  if (const char* in = std::getenv("VBL_IN_NETNS"); in && std::string(in) == "1") {
    return std::system("ip link set lo up") == 0;
  }
  if (std::system("unshare --net true 2>/dev/null") != 0) return false;
  std::vector<char*> v = {const_cast<char*>("unshare"), const_cast<char*>("--net")};
  const std::string self = fs::read_symlink("/proc/self/exe").string();
  v.push_back(const_cast<char*>(self.c_str()));
  for (int i = 1; i < argc; ++i) v.push_back(argv[i]);
  v.push_back(nullptr);
  setenv("VBL_IN_NETNS", "1", 1);
  execvp("unshare", v.data());
  return false;  // exec failed
}

GigeRig::GigeRig(const std::string& shot, const std::string& rig_file) {
  const std::string capture = (fs::read_symlink("/proc/self/exe").parent_path() / "vbl-capture").string();
  nlohmann::json rig = nlohmann::json::parse(std::ifstream(shot + "/calib/rig.json"));
  std::vector<std::string> logs;
  for (std::size_t n = 0; n < rig["sensors"].size(); ++n) {
    const std::string address = fmt::format("127.0.0.{}", n + 2), serial = fmt::format("GV0{}", n);
    if (std::system(fmt::format("ip addr add {}/8 dev lo 2>/dev/null", address).c_str()) != 0) {
      // Already there from an earlier run in this namespace.
    }
    const std::string id = rig["sensors"][n]["id"];
    logs.push_back(fmt::format("{}/serve-{}.log", fs::path(rig_file).parent_path().string(), id));
    servers_.push_back(Spawn({capture, "serve-gige", "--raw", fmt::format("{}/raw/{}.####.exr", shot, id), "--address", address,
                              "--serial", serial},
                             logs.back()));
    rig["sensors"][n]["acquisition"] = {{"source", "aravis:Aravis-Fake-" + serial}};
  }
  // Each server says its pixel format at once and "serving" once its frames are loaded.
  for (std::size_t n = 0; n < logs.size(); ++n) {
    std::string text;
    for (int i = 0; i < 1200 && text.find("serving") == std::string::npos; ++i) {
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
      text = Slurp(logs[n]);
    }
    if (text.find("serving") == std::string::npos) Fail("{}: the camera did not start: {}", logs[n], text);
    const std::size_t at = text.find("pixel format ");
    std::istringstream format(text.substr(at + 13));
    std::string name;
    format >> name;
    rig["sensors"][n]["acquisition"]["pixel_format"] = name;
  }
  std::ofstream(rig_file) << rig.dump(1);
}

GigeRig::~GigeRig() {
  for (pid_t p : servers_) kill(p, SIGTERM);
  for (pid_t p : servers_) waitpid(p, nullptr, 0);
}

}  // namespace vbl::bench
