// skyreg/dropin/text_output.h: small text files of the drop-in programs (.ini, .log, text
// tables), written atomically through util/output_file.h (temporary file, then rename).
#pragma once

#include <string>
#include <vector>

namespace skyreg {

// The lines a drop-in program reports about its arguments before it works: "Warning: ..." per
// value it could not read, then one "Ignored: ..." line naming the options it did not use.
std::vector<std::string> ArgumentReport(const std::vector<std::string>& warnings,
                                        const std::vector<std::string>& ignored);

// Writes `text` to `path`; throws InputError naming `what` and the path when it cannot.
void WriteTextFile(const std::string& path, const std::string& text, const std::string& what);

}  // namespace skyreg
