#include "calibrate/color_clf.h"

#include <fmt/format.h>

#include "core/atomic_file.h"
#include "core/color_space.h"
#include "core/error.h"

namespace vbl::calibrate {

void WriteColorClf(const std::string& path, const ColorTransform& fit) {
  const ColorConfig& colour = ColorConfig::Current();
  const auto to_rec709 = colour.Conversion(colour.working(), kLinearRec709).Matrix();
  if (!to_rec709) Fail("{}: the working space '{}' is not linear: no matrix takes it to linear Rec.709", path, colour.working());
  std::string clf = fmt::format(
      "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n"
      "<ProcessList compCLFversion=\"3\" id=\"vbl-camera-native\" name=\"vbl - camera native\">\n"
      "  <Description>vbl-calibrate color: the probe camera's native RGB to the working space ({}), then to linear "
      "Rec.709</Description>\n"
      "  <Matrix inBitDepth=\"32f\" outBitDepth=\"32f\">\n    <Array dim=\"3 4\">\n",
      colour.working());
  for (int i = 0; i < 3; ++i)
    clf += fmt::format("      {:.10g} {:.10g} {:.10g} {:.10g}\n", fit.matrix.m[i][0], fit.matrix.m[i][1], fit.matrix.m[i][2],
                       fit.offset[i]);
  clf += "    </Array>\n  </Matrix>\n";
  if (fit.exponent[0] != 1 || fit.exponent[1] != 1 || fit.exponent[2] != 1) {
    // plate = max(0, M x + o)^e per channel: CLF's basicFwd exponent.
    clf += "  <Exponent inBitDepth=\"32f\" outBitDepth=\"32f\" style=\"basicFwd\">\n";
    for (int c = 0; c < 3; ++c) clf += fmt::format("    <ExponentParams channel=\"{}\" exponent=\"{:.10g}\"/>\n", "RGB"[c], fit.exponent[c]);
    clf += "  </Exponent>\n";
  }
  const std::array<float, 9>& m = *to_rec709;
  if (m != std::array<float, 9>{1, 0, 0, 0, 1, 0, 0, 0, 1}) {
    clf += "  <Matrix inBitDepth=\"32f\" outBitDepth=\"32f\">\n    <Array dim=\"3 3\">\n";
    for (int i = 0; i < 3; ++i) clf += fmt::format("      {:.10g} {:.10g} {:.10g}\n", m[3 * i], m[3 * i + 1], m[3 * i + 2]);
    clf += "    </Array>\n  </Matrix>\n";
  }
  clf += "</ProcessList>\n";
  WriteTextAtomically(path, clf);
}

}  // namespace vbl::calibrate
