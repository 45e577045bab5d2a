// Tests of the image readers and writers. Fixtures are written at test time by the libraries
// themselves (cfitsio, libtiff, libjpeg) or by hand (PNG via zlib), so the readers are checked
// against independent encoders; our FITS writer is checked with astropy when available.
#include "skyreg/image/image_io.h"

#include <fitsio.h>
#include <gtest/gtest.h>
#include <tiffio.h>
#include <unistd.h>
#include <zlib.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <random>
#include <string>
#include <vector>
// jpeglib.h needs FILE and size_t declared first.
#include <jpeglib.h>

namespace skyreg {
namespace {

namespace fs = std::filesystem;

// One scratch directory per test process, removed at exit.
fs::path TempDir() {
  struct Scratch {
    fs::path dir = fs::temp_directory_path() / ("skyreg_image_test_" + std::to_string(getpid()));
    Scratch() { fs::create_directories(dir); }
    ~Scratch() {
      std::error_code ec;
      fs::remove_all(dir, ec);
    }
  };
  static Scratch scratch;
  return scratch.dir;
}

// A deterministic test pattern with distinct values per pixel: value(u, v) in [0, 250].
double Pattern(int u, int v) { return (u * 7 + v * 13) % 251; }

void WriteBytes(const fs::path& path, const std::string& bytes) {
  std::ofstream(path, std::ios::binary) << bytes;
}

std::string ReadBytes(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

void Truncate(const fs::path& from, const fs::path& to, double fraction) {
  std::string bytes = ReadBytes(from);
  WriteBytes(to, bytes.substr(0, static_cast<size_t>(bytes.size() * fraction)));
}

// Writes a FITS image with cfitsio: BITPIX `bitpix`, physical value = Pattern * scale + zero,
// stored with BSCALE/BZERO when given. `compress` writes a tile-compressed (RICE/GZIP) HDU.
void WriteFitsFixture(const fs::path& path, int bitpix, double bscale, double bzero,
                      int w, int h, int compress = 0, bool extension = false) {
  fs::remove(path);
  fitsfile* f = nullptr;
  int status = 0;
  fits_create_diskfile(&f, path.c_str(), &status);
  long naxes[2] = {w, h};
  if (extension) fits_create_img(f, BYTE_IMG, 0, nullptr, &status);  // empty primary
  if (compress) fits_set_compression_type(f, compress, &status);
  fits_create_img(f, bitpix, 2, naxes, &status);
  if (bscale != 1.0 || bzero != 0.0) {
    fits_update_key(f, TDOUBLE, "BSCALE", &bscale, nullptr, &status);
    fits_update_key(f, TDOUBLE, "BZERO", &bzero, nullptr, &status);
    fits_set_bscale(f, bscale, bzero, &status);
  }
  char date[] = "2016-12-20T15:30:00";
  double lat = 47.25;
  fits_update_key(f, TSTRING, "DATE-OBS", date, const_cast<char*>("UTC start"), &status);
  fits_update_key(f, TDOUBLE, "SITELAT", &lat, nullptr, &status);
  std::vector<double> values(size_t(w) * h);
  for (int v = 0; v < h; ++v)
    for (int u = 0; u < w; ++u) values[size_t(v) * w + u] = Pattern(u, v) * bscale + bzero;
  long first[2] = {1, 1};
  if (compress) {
    // cfitsio writes compressed images only in their own data type.
    std::vector<short> shorts(values.begin(), values.end());
    fits_write_pix(f, TSHORT, first, shorts.size(), shorts.data(), &status);
  } else {
    fits_write_pix(f, TDOUBLE, first, values.size(), values.data(), &status);
  }
  fits_close_file(f, &status);
  ASSERT_EQ(status, 0) << "cfitsio fixture writer failed with status " << status;
}

void ExpectPattern(const Image& image, int w, int h, double scale, double zero, double tol) {
  ASSERT_EQ(image.width, w);
  ASSERT_EQ(image.height, h);
  for (int v = 0; v < h; ++v)
    for (int u = 0; u < w; ++u)
      ASSERT_NEAR(image.at(u, v), Pattern(u, v) * scale + zero, tol) << "at " << u << "," << v;
}

TEST(ReadImage, FitsEveryBitpix) {
  const fs::path dir = TempDir();
  struct Case { int bitpix; double bscale, bzero; };
  // BITPIX 16 with BZERO 32768 is the unsigned-16 convention; 8 with BZERO -128 is signed bytes.
  const Case cases[] = {{BYTE_IMG, 1, 0},       {SHORT_IMG, 1, 0},   {SHORT_IMG, 1, 32768},
                        {SHORT_IMG, 2.5, 100},  {LONG_IMG, 1, 0},    {LONGLONG_IMG, 1, 0},
                        {FLOAT_IMG, 1, 0},      {DOUBLE_IMG, 1, 0},  {LONG_IMG, 0.5, -7}};
  for (const Case& c : cases) {
    const fs::path path = dir / ("bitpix" + std::to_string(c.bitpix) + ".fits");
    WriteFitsFixture(path, c.bitpix, c.bscale, c.bzero, 37, 23);
    // float holds every value here exactly except BSCALE products near 1e-5 relative.
    ExpectPattern(ReadImage(path), 37, 23, c.bscale, c.bzero, 1e-3);
  }
}

TEST(ReadImage, FitsRowOrderIsFileOrder) {
  // conventions.md: FITS row 1 is v = 0. Pattern(0,1) = 13 is the first pixel of FITS row 2.
  const fs::path path = TempDir() / "rows.fits";
  WriteFitsFixture(path, SHORT_IMG, 1, 0, 5, 4);
  Image image = ReadImage(path);
  EXPECT_EQ(image.at(0, 1), 13.0f);
  EXPECT_EQ(image.at(1, 0), 7.0f);
}

TEST(ReadImage, FitsTileCompressedAndChosenHdu) {
  const fs::path dir = TempDir();
  for (int method : {RICE_1, GZIP_1}) {
    const fs::path path = dir / ("compressed" + std::to_string(method) + ".fits");
    WriteFitsFixture(path, SHORT_IMG, 1, 0, 64, 48, method);
    ExpectPattern(ReadImage(path), 64, 48, 1, 0, 0.0);  // lossless for integers
    FitsHeader header = ReadFitsHeader(path);
    EXPECT_EQ(header.GetString("DATE-OBS").value_or(""), "2016-12-20T15:30:00");
    EXPECT_EQ(header.GetInt("ZNAXIS1").value_or(0), 64);
  }
  const fs::path ext = dir / "extension.fits";
  WriteFitsFixture(ext, FLOAT_IMG, 1, 0, 20, 10, 0, /*extension=*/true);
  ExpectPattern(ReadImage(ext), 20, 10, 1, 0, 0.0);  // HDU 0: first HDU with an image
  ReadImageOptions options;
  options.hdu = 2;
  ExpectPattern(ReadImage(ext, options), 20, 10, 1, 0, 0.0);
  options.hdu = 1;  // the empty primary HDU
  EXPECT_THROW(ReadImage(ext, options), InputError);
  options.hdu = 5;
  EXPECT_THROW(ReadImage(ext, options), InputError);
}

// The reader moves through a large image in 1 MiB pieces and skips the data of one HDU by its
// size to check the next header: a 1100 x 700 unsigned-16 primary image (1.5 MB, two pieces),
// then an image extension. A structural keyword of the extension made non-numeric afterwards
// must still be found behind the primary's data.
TEST(ReadImage, FitsLargeImageThenExtension) {
  const fs::path path = TempDir() / "large_then_ext.fits";
  fs::remove(path);
  fitsfile* f = nullptr;
  int status = 0;
  fits_create_diskfile(&f, path.c_str(), &status);
  const int w = 1100, h = 700;
  long naxes[2] = {w, h};
  fits_create_img(f, USHORT_IMG, 2, naxes, &status);  // BITPIX 16, BZERO 32768
  std::vector<unsigned short> values(size_t(w) * h);
  for (int v = 0; v < h; ++v)
    for (int u = 0; u < w; ++u) values[size_t(v) * w + u] = (u * 97 + v * 31) % 65536;
  long first[2] = {1, 1};
  fits_write_pix(f, TUSHORT, first, values.size(), values.data(), &status);
  long ext_axes[2] = {20, 10};
  fits_create_img(f, FLOAT_IMG, 2, ext_axes, &status);
  std::vector<float> ext(200);
  for (int i = 0; i < 200; ++i) ext[i] = 0.25f * i;
  fits_write_pix(f, TFLOAT, first, ext.size(), ext.data(), &status);
  fits_close_file(f, &status);
  ASSERT_EQ(status, 0) << "cfitsio fixture writer failed with status " << status;

  const Image image = ReadImage(path);
  ASSERT_EQ(image.width, w);
  ASSERT_EQ(image.height, h);
  for (size_t i = 0; i < values.size(); ++i) {
    ASSERT_EQ(image.pixels[i], float(values[i])) << "pixel " << i;  // exact: integers < 2^24
  }
  ReadImageOptions second;
  second.hdu = 2;
  const Image extension = ReadImage(path, second);
  ASSERT_EQ(extension.width, 20);
  for (int i = 0; i < 200; ++i) ASSERT_EQ(extension.pixels[i], 0.25f * i);

  // The extension's NAXIS1 value replaced by text cfitsio would choke on.
  std::string bytes = ReadBytes(path);
  const size_t ext_start = bytes.find("XTENSION= 'IMAGE");
  ASSERT_NE(ext_start, std::string::npos);
  const size_t card = bytes.find("NAXIS1  =", ext_start);
  ASSERT_NE(card, std::string::npos);
  bytes.replace(card + 10, 20, "       (          20");
  const fs::path damaged = TempDir() / "large_then_bad_ext.fits";
  WriteBytes(damaged, bytes);
  try {
    ReadImage(damaged);
    ADD_FAILURE() << "no InputError for the damaged extension header";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("corrupt FITS header: NAXIS1"), std::string::npos)
        << e.what();
  }
}

TEST(ReadFitsHeader, TypedGetters) {
  const fs::path path = TempDir() / "header.fits";
  WriteFitsFixture(path, SHORT_IMG, 1, 0, 8, 8);
  FitsHeader header = ReadFitsHeader(path);
  EXPECT_EQ(header.GetString("DATE-OBS").value_or(""), "2016-12-20T15:30:00");
  EXPECT_EQ(header.GetDouble("sitelat").value_or(0), 47.25);
  EXPECT_EQ(header.GetInt("NAXIS1").value_or(0), 8);
  EXPECT_EQ(header.GetBool("SIMPLE").value_or(false), true);
  EXPECT_FALSE(header.GetDouble("DATE-OBS").has_value());  // not a number
  EXPECT_FALSE(header.GetString("SITELONG").has_value());  // absent
  EXPECT_EQ(header.Find("DATE-OBS")->comment, "UTC start");
}

TEST(WriteFits, U16RoundTripClipsAndRounds) {
  const fs::path path = TempDir() / "written.fits";
  Image image(6, 3);
  for (int i = 0; i < 18; ++i) image.pixels[i] = i * 1000.3f;
  image.pixels[0] = -5.0f;      // clipped to 0
  image.pixels[17] = 70000.0f;  // clipped to 65535
  WriteFitsU16(path, image, {{"EXPTIME", 2.5, "exposure [s]"},
                             {"OBJECT", std::string("it's M42"), ""},
                             {"GAIN", 100LL, "camera gain"},
                             {"SIMULATE", true, "rendered by skyreg"}});
  Image back = ReadImage(path);
  ASSERT_EQ(back.width, 6);
  ASSERT_EQ(back.height, 3);
  EXPECT_EQ(back.pixels[0], 0.0f);
  EXPECT_EQ(back.pixels[17], 65535.0f);
  for (int i = 1; i < 17; ++i) EXPECT_EQ(back.pixels[i], std::round(image.pixels[i]));
  FitsHeader header = ReadFitsHeader(path);
  EXPECT_EQ(header.GetInt("BITPIX").value_or(0), 16);
  EXPECT_EQ(header.GetDouble("BZERO").value_or(0), 32768.0);
  EXPECT_EQ(header.GetDouble("EXPTIME").value_or(0), 2.5);
  EXPECT_EQ(header.Find("EXPTIME")->comment, "exposure [s]");
  EXPECT_EQ(header.GetString("OBJECT").value_or(""), "it's M42");
  EXPECT_EQ(header.GetInt("GAIN").value_or(0), 100);
  EXPECT_EQ(header.GetBool("SIMULATE").value_or(false), true);

  WriteFitsF32(path, image);
  EXPECT_EQ(ReadImage(path).pixels, image.pixels);
  EXPECT_EQ(ReadFitsHeader(path).GetInt("BITPIX").value_or(0), -32);
}

TEST(WriteFits, AstropyReadsOurU16) {
  // Independent reader: astropy must see the same unsigned values and orientation.
  if (std::system("/usr/bin/python3 -c 'import astropy' 2>/dev/null") != 0) {
    GTEST_SKIP() << "/usr/bin/python3 with astropy not available";
  }
  const fs::path path = TempDir() / "astropy.fits";
  Image image(4, 3);
  for (int i = 0; i < 12; ++i) image.pixels[i] = 60000.0f + i;  // needs BZERO to be unsigned
  WriteFitsU16(path, image);
  const std::string command = "/usr/bin/python3 -c \"from astropy.io import fits; d=fits.getdata('" +
                              path.string() + "'); print(d.shape[0], d.shape[1], int(d[1,2]), "
                              "int(d[0,0]), d.dtype)\"";
  FILE* pipe = popen(command.c_str(), "r");
  ASSERT_NE(pipe, nullptr);
  char buffer[256] = {0};
  ASSERT_NE(fgets(buffer, sizeof(buffer), pipe), nullptr);
  pclose(pipe);
  // shape (rows, cols) = (3, 4); d[1,2] is row v=1, column u=2 -> 60000 + 1*4 + 2.
  EXPECT_EQ(std::string(buffer), "3 4 60006 60000 uint16\n");
}

// Writes a TIFF with libtiff: `samples` 1 or 3, 8 or 16 bits, sample s of pixel = Pattern + 3 s.
void WriteTiffFixture(const fs::path& path, int bits, int samples, int w, int h) {
  TIFF* tiff = TIFFOpen(path.c_str(), "w");
  ASSERT_NE(tiff, nullptr);
  TIFFSetField(tiff, TIFFTAG_IMAGEWIDTH, w);
  TIFFSetField(tiff, TIFFTAG_IMAGELENGTH, h);
  TIFFSetField(tiff, TIFFTAG_BITSPERSAMPLE, bits);
  TIFFSetField(tiff, TIFFTAG_SAMPLESPERPIXEL, samples);
  TIFFSetField(tiff, TIFFTAG_PLANARCONFIG, PLANARCONFIG_CONTIG);
  TIFFSetField(tiff, TIFFTAG_PHOTOMETRIC, samples == 3 ? PHOTOMETRIC_RGB : PHOTOMETRIC_MINISBLACK);
  TIFFSetField(tiff, TIFFTAG_ROWSPERSTRIP, 4);
  std::vector<uint8_t> row(size_t(w) * samples * bits / 8);
  for (int v = 0; v < h; ++v) {
    for (int u = 0; u < w; ++u) {
      for (int s = 0; s < samples; ++s) {
        const int value = static_cast<int>(Pattern(u, v)) * (bits == 16 ? 200 : 1) + 3 * s;
        const size_t i = size_t(u) * samples + s;
        if (bits == 8) row[i] = static_cast<uint8_t>(value);
        else reinterpret_cast<uint16_t*>(row.data())[i] = static_cast<uint16_t>(value);
      }
    }
    TIFFWriteScanline(tiff, row.data(), v, 0);
  }
  TIFFClose(tiff);
}

TEST(ReadImage, TiffMonoAndRgb) {
  const fs::path dir = TempDir();
  for (int bits : {8, 16}) {
    for (int samples : {1, 3}) {
      std::string name = "t";
      name += std::to_string(bits);
      name += "_";
      name += std::to_string(samples);
      name += ".tiff";
      const fs::path path = dir / name;
      WriteTiffFixture(path, bits, samples, 19, 11);
      const double scale = bits == 16 ? 200 : 1;
      // RGB = (p, p+3, p+6): luminance p + 3 * (0.7152 + 2 * 0.0722) = p + 2.5788.
      const double offset = samples == 3 ? 3 * (0.7152 + 2 * 0.0722) : 0.0;
      ExpectPattern(ReadImage(path), 19, 11, scale, offset, 0.02);  // float rounding at 5e4
    }
  }
}

// A PNG encoded by hand (zlib + CRC, filter 0), independent of libpng's writer.
std::string HandMadePng(int w, int h, int bit_depth, int color_type, int channels,
                        const std::vector<uint16_t>& samples) {
  auto be32 = [](uint32_t x) {
    return std::string{char(x >> 24), char(x >> 16), char(x >> 8), char(x)};
  };
  auto chunk = [&](const std::string& type, const std::string& data) {
    std::string body = type + data;
    uLong crc = crc32(0, reinterpret_cast<const Bytef*>(body.data()), body.size());
    return be32(data.size()) + body + be32(static_cast<uint32_t>(crc));
  };
  std::string ihdr = be32(w) + be32(h) + char(bit_depth) + char(color_type) + '\0' + '\0' + '\0';
  std::string raw;
  for (int v = 0; v < h; ++v) {
    raw += '\0';
    for (int i = 0; i < w * channels; ++i) {
      uint16_t s = samples[size_t(v) * w * channels + i];
      if (bit_depth == 16) raw += char(s >> 8);
      raw += char(s & 0xff);
    }
  }
  uLongf size = compressBound(raw.size());
  std::string z(size, '\0');
  compress(reinterpret_cast<Bytef*>(z.data()), &size, reinterpret_cast<const Bytef*>(raw.data()),
           raw.size());
  z.resize(size);
  return std::string("\x89PNG\r\n\x1a\n", 8) + chunk("IHDR", ihdr) + chunk("IDAT", z) +
         chunk("IEND", "");
}

TEST(ReadImage, PngGrey16AndRgba8FromIndependentEncoder) {
  const fs::path dir = TempDir();
  const int w = 13, h = 7;
  std::vector<uint16_t> grey, rgba;
  for (int v = 0; v < h; ++v) {
    for (int u = 0; u < w; ++u) {
      grey.push_back(static_cast<uint16_t>(Pattern(u, v) * 250));
      for (int s = 0; s < 4; ++s) rgba.push_back(static_cast<uint16_t>(Pattern(u, v)));
    }
  }
  WriteBytes(dir / "grey16.png", HandMadePng(w, h, 16, 0, 1, grey));
  ExpectPattern(ReadImage(dir / "grey16.png"), w, h, 250, 0, 0.0);
  WriteBytes(dir / "rgba8.png", HandMadePng(w, h, 8, 6, 4, rgba));
  // R = G = B = p: luminance p (weights sum to 1); float rounding only.
  ExpectPattern(ReadImage(dir / "rgba8.png"), w, h, 1, 0, 1e-3);
}

TEST(WritePng, RoundTrip8And16GreyAndRgb) {
  const fs::path dir = TempDir();
  Raster8 rgb(5, 4, 3);
  for (size_t i = 0; i < rgb.data.size(); ++i) rgb.data[i] = static_cast<uint8_t>(i % 3 == 0 ? 200 : 0);
  WritePng8(dir / "rgb8.png", rgb);
  Image back = ReadImage(dir / "rgb8.png");
  ASSERT_EQ(back.width, 5);
  EXPECT_NEAR(back.at(2, 3), 0.2126 * 200, 1e-3);  // pure red -> 0.2126 R
  Image image(9, 6);
  for (int v = 0; v < 6; ++v)
    for (int u = 0; u < 9; ++u) image.at(u, v) = static_cast<float>(Pattern(u, v) * 261);
  WritePng16(dir / "grey16.png", image);
  EXPECT_EQ(ReadImage(dir / "grey16.png").pixels, image.pixels);
}

void WriteJpegFixture(const fs::path& path, int w, int h, int components) {
  FILE* file = std::fopen(path.c_str(), "wb");
  ASSERT_NE(file, nullptr);
  jpeg_compress_struct cinfo;
  jpeg_error_mgr jerr;
  cinfo.err = jpeg_std_error(&jerr);
  jpeg_create_compress(&cinfo);
  jpeg_stdio_dest(&cinfo, file);
  cinfo.image_width = w;
  cinfo.image_height = h;
  cinfo.input_components = components;
  cinfo.in_color_space = components == 3 ? JCS_RGB : JCS_GRAYSCALE;
  jpeg_set_defaults(&cinfo);
  jpeg_set_quality(&cinfo, 100, TRUE);
  jpeg_start_compress(&cinfo, TRUE);
  std::vector<JSAMPLE> row(size_t(w) * components);
  while (cinfo.next_scanline < cinfo.image_height) {
    for (int u = 0; u < w; ++u)
      for (int c = 0; c < components; ++c)
        row[size_t(u) * components + c] = static_cast<JSAMPLE>(u * 4 + cinfo.next_scanline);
    JSAMPROW p = row.data();
    jpeg_write_scanlines(&cinfo, &p, 1);
  }
  jpeg_finish_compress(&cinfo);
  jpeg_destroy_compress(&cinfo);
  std::fclose(file);
}

TEST(ReadImage, JpegGreyAndRgb) {
  const fs::path dir = TempDir();
  for (int components : {1, 3}) {
    const fs::path path = dir / ("j" + std::to_string(components) + ".jpg");
    WriteJpegFixture(path, 48, 32, components);
    Image image = ReadImage(path);
    ASSERT_EQ(image.width, 48);
    ASSERT_EQ(image.height, 32);
    // Quality-100 JPEG of a smooth ramp: a few counts of DCT/colour-conversion error.
    for (int v = 0; v < 32; ++v)
      for (int u = 0; u < 48; ++u) ASSERT_NEAR(image.at(u, v), u * 4 + v, 4.0);
  }
}

// Every damaged or mislabelled file gives an InputError whose message names the file.
void ExpectInputErrorNaming(const fs::path& path, const std::string& fragment = "") {
  try {
    ReadImage(path);
    ADD_FAILURE() << "no error for " << path;
  } catch (const InputError& e) {
    const std::string message = e.what();
    std::cout << "  error for " << path.filename() << ": " << message << "\n";
    EXPECT_NE(message.find(path.string()), std::string::npos) << message;
    if (!fragment.empty()) {
      EXPECT_NE(message.find(fragment), std::string::npos) << message;
    }
  }
}

TEST(ReadImage, DamagedFilesNameTheFile) {
  const fs::path dir = TempDir();
  WriteBytes(dir / "empty.fits", "");
  ExpectInputErrorNaming(dir / "empty.fits", "empty");
  ExpectInputErrorNaming(dir / "missing.png", "no such file");

  WriteFitsFixture(dir / "whole.fits", FLOAT_IMG, 1, 0, 200, 100);
  Truncate(dir / "whole.fits", dir / "truncated.fits", 0.5);
  ExpectInputErrorNaming(dir / "truncated.fits");

  WriteTiffFixture(dir / "whole.tiff", 16, 1, 200, 100);
  Truncate(dir / "whole.tiff", dir / "truncated.tiff", 0.5);
  ExpectInputErrorNaming(dir / "truncated.tiff");

  Image image(200, 100, 1000.0f);
  for (size_t i = 0; i < image.pixels.size(); ++i) image.pixels[i] = float((i * 7919) % 65536);
  WritePng16(dir / "whole.png", image);
  Truncate(dir / "whole.png", dir / "truncated.png", 0.5);
  ExpectInputErrorNaming(dir / "truncated.png");

  WriteJpegFixture(dir / "whole.jpg", 200, 100, 3);
  Truncate(dir / "whole.jpg", dir / "truncated.jpg", 0.5);
  ExpectInputErrorNaming(dir / "truncated.jpg");

  // Right magic bytes, garbage after them.
  std::mt19937 rng(7);
  std::string garbage(4000, '\0');
  for (char& c : garbage) c = static_cast<char>(rng());
  WriteBytes(dir / "corrupt.png", std::string("\x89PNG\r\n\x1a\n", 8) + garbage);
  ExpectInputErrorNaming(dir / "corrupt.png");
  WriteBytes(dir / "corrupt.jpg", "\xff\xd8\xff" + garbage);
  ExpectInputErrorNaming(dir / "corrupt.jpg");
  WriteBytes(dir / "corrupt.fits", "SIMPLE  = garbage" + garbage);
  ExpectInputErrorNaming(dir / "corrupt.fits");
  WriteBytes(dir / "text.cr2", "this is not a raw file at all" + garbage);
  ExpectInputErrorNaming(dir / "text.cr2");

  // Content is another format than the name says.
  fs::copy_file(dir / "whole.png", dir / "png_named.fits", fs::copy_options::overwrite_existing);
  ExpectInputErrorNaming(dir / "png_named.fits", "the name says FITS but the content is PNG");
  WriteBytes(dir / "text.jpg", "hello, world");
  ExpectInputErrorNaming(dir / "text.jpg", "not a JPEG file");
  ReadImageOptions lenient;
  lenient.ignore_extension = true;
  EXPECT_EQ(ReadImage(dir / "png_named.fits", lenient).width, 200);
}

TEST(ReadImage, RealImagesHaveTheirSizes) {
  const fs::path root = fs::path(SKYREG_SHARED_DATA_DIR) / "real" / "images";
  if (!fs::exists(root)) GTEST_SKIP() << "shared real images absent: " << root;
  struct Known { const char* file; int width, height; };
  // Sizes from the files' own headers (`file` command).
  const Known known[] = {
      {"tetra3/2019-07-29T204726_Alt40_Azi-135_Try1.tiff", 1024, 768},
      {"cedar-solve/jan1_g90_e100ms.jpg", 1280, 960},
      {"cedar-solve/orion_trees.jpg", 507, 507},
      {"astrometry.net/m44-1910-04-01.jpg", 3000, 3000},
      {"astrometry.net/apod4.jpg", 719, 507},
  };
  for (const Known& k : known) {
    Image image = ReadImage(root / k.file);
    EXPECT_EQ(image.width, k.width) << k.file;
    EXPECT_EQ(image.height, k.height) << k.file;
  }
  int count = 0;
  for (const auto& entry : fs::recursive_directory_iterator(root)) {
    if (!entry.is_regular_file()) continue;
    EXPECT_NO_THROW(ReadImage(entry.path())) << entry.path();
    ++count;
  }
  EXPECT_GT(count, 20);
}

}  // namespace
}  // namespace skyreg
