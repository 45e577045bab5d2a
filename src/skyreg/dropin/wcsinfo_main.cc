// wcsinfo: astrometry.net's wcsinfo on a .wcs file (dropin/wcs_info.h): its "key value" lines.
#include <exception>
#include <iostream>
#include <string>

#include "skyreg/dropin/wcs_info.h"

int main(int argc, char** argv) {
  if (argc != 2 || std::string(argv[1]) == "-h" || std::string(argv[1]) == "--help") {
    std::cerr << "Usage: " << argv[0] << " <wcs-file>\n";
    return argc == 2 ? 0 : 255;
  }
  try {
    for (const std::string& line : skyreg::WcsinfoLines(skyreg::FieldInfoFromFile(argv[1]))) std::cout << line << "\n";
    return 0;
  } catch (const std::exception& e) {
    std::cerr << "wcsinfo: " << e.what() << "\n";
    return 255;  // astrometry.net's wcsinfo returns -1
  }
}
