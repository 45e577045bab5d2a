// Writing a SimulationResult to disk (simulate_rig.h): FITS, PNG preview, truth JSON, rigs.
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <system_error>

#include "skyreg/image/preview.h"
#include "skyreg/simulate/simulate_rig.h"
#include "skyreg/util/error.h"
#include "skyreg/util/paths.h"

namespace skyreg::simulate {
namespace {

Raster8 AsRaster8(const Image& image) {
  Raster8 raster(image.width, image.height, 1);
  for (size_t i = 0; i < raster.data.size(); ++i) {
    raster.data[i] = static_cast<uint8_t>(std::clamp(std::lround(image.pixels[i]), 0L, 255L));
  }
  return raster;
}

}  // namespace

std::vector<std::filesystem::path> WriteSimulation(const SimulationResult& result,
                                                   const std::filesystem::path& out_dir) {
  std::error_code ec;
  std::filesystem::create_directories(out_dir, ec);
  SKYREG_REQUIRE(!ec && std::filesystem::is_directory(out_dir),
                 out_dir.string() << ": cannot create the output directory: " << ec.message());
  std::vector<std::filesystem::path> written;
  for (const SimulatedImage& image : result.images) {
    const std::filesystem::path fits = out_dir / (image.stem + ".fits");
    WriteFitsU16(fits, image.render.image, image.fits_cards);
    written.push_back(fits);
    const std::filesystem::path png = out_dir / (image.stem + ".png");
    if (image.adc_bits <= 8) {
      // An 8-bit camera's frame is its own preview: the PNG holds the ADU as recorded.
      WritePng8(png, AsRaster8(image.render.image));
    } else {
      WritePng8(png, AsinhPreview(image.render.image));
    }
    written.push_back(png);
    const std::filesystem::path truth = out_dir / (image.stem + ".truth.json");
    WriteFileAtomically(truth, image.truth.dump(1) + "\n");
    written.push_back(truth);
  }
  const std::filesystem::path rig = out_dir / "rig.json";
  WriteRigFile(rig, result.user_rig);
  written.push_back(rig);
  const std::filesystem::path input = out_dir / "input_rig.json";
  WriteFileAtomically(input, result.input_rig.dump(2) + "\n");
  written.push_back(input);
  return written;
}

}  // namespace skyreg::simulate
