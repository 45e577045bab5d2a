// skyreg/image/fits_tiles.h: checks of a tile-compressed FITS image before cfitsio decodes any
// tile (internal header of image; docs/limits.md "tile-compressed FITS").
#pragma once

#include <cstddef>
#include <filesystem>

#include "skyreg/util/cfitsio_api.h"

namespace skyreg::image_internal {

// Throws InputError naming `path`, the compression and the tile unless the tile-compressed
// image open at `fptr` (its current HDU) is one skyreg lets cfitsio decode:
//  - ZCMPTYPE RICE_1 / RICE_ONE: every tile walked by RiceTileIsSafe;
//  - GZIP_1 / GZIP_2: every tile inflated first with zlib into a buffer of exactly the tile's
//    decoded size (ZTILE x bytes per pixel), which must be where the stream ends;
//  - NOCOMPRESS: every tile's UNCOMPRESSED_DATA holds exactly the tile's pixel count;
//  - HCOMPRESS_1, PLIO_1, BZIP2_1 and anything else: refused (why: fits_tiles.cc).
// And for every type: ZBITPIX one of 8, 16, 32, 64, -32, -64; 1 <= ZNAXIS <= 6;
// 1 <= ZTILEn <= ZNAXISn; one table row per tile; every heap descriptor of every
// variable-length column inside the heap (PCOUNT); ZQUANTIZ a known method; ZDITHER0 in
// 1..10000; Rice BLOCKSIZE 16 or 32 and BYTEPIX the tile data's width.
// The caller has checked the image's declared size (pixels <= kMaxImagePixels) first.
void CheckCompressedImage(fitsfile* fptr, const std::filesystem::path& path);

// Walks one RICE_1 tile (nx pixels, blocks of `nblock`, `bytepix` bytes per pixel) as
// cfitsio 4.2's fits_rdecomp* consume it, but bounded: false when the decoder would read past
// the tile's `size` bytes.
bool RiceTileIsSafe(const unsigned char* c, size_t size, long long nx, long long nblock,
                    int bytepix);

}  // namespace skyreg::image_internal
