// bench/live's rig of GigE Vision cameras on loopback: each sensor of a take served by
// `vbl-capture serve-gige` on its own 127.0.0.N, which needs a private network namespace (one
// camera per address; see tests/e2e/live_gige.sh). Serving processes stop with the object.
#pragma once

#include <string>
#include <sys/types.h>
#include <vector>

namespace vbl::bench {

// Re-runs this program inside `unshare --net` with the loopback up, unless it already is there
// (VBL_IN_NETNS=1). Returns false where no namespace can be made (not root): run without it.
bool EnterNetworkNamespace(int argc, char** argv);

class GigeRig {
 public:
  // Serves shot/raw/<sensor>.####.exr for every sensor of shot/calib/rig.json and writes
  // `rig_file`, the calibration's rig with each sensor's source its camera.
  GigeRig(const std::string& shot, const std::string& rig_file);
  ~GigeRig();
  GigeRig(const GigeRig&) = delete;
  GigeRig& operator=(const GigeRig&) = delete;

 private:
  std::vector<pid_t> servers_;
};

}  // namespace vbl::bench
