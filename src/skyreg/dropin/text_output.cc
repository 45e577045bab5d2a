// skyreg/dropin/text_output.cc: see text_output.h.
#include "skyreg/dropin/text_output.h"

#include <fstream>
#include <string>
#include <vector>

#include "skyreg/util/error.h"
#include "skyreg/util/output_file.h"

namespace skyreg {

void WriteTextFile(const std::string& path, const std::string& text, const std::string& what) {
  OutputFile output(path, what);
  {
    std::ofstream out(output.temporary(), std::ios::binary | std::ios::trunc);
    out << text;
    out.flush();
    SKYREG_REQUIRE(out, path << ": cannot write the " << what << " (disk full?)");
  }
  output.Commit();
}

std::vector<std::string> ArgumentReport(const std::vector<std::string>& warnings,
                                        const std::vector<std::string>& ignored) {
  std::vector<std::string> lines;
  for (const std::string& w : warnings) lines.push_back("Warning: " + w);
  if (!ignored.empty()) {
    std::string text = "Ignored:";
    for (const std::string& s : ignored) text += " " + s;
    lines.push_back(text);
  }
  return lines;
}

}  // namespace skyreg
