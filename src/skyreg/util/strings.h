// skyreg/util/strings.h: strict text parsing used by the file readers and the CLI.
// Every function throws InputError naming `what` (for example "hip_main.dat:123 RAdeg") when the
// text is not entirely a number of the expected kind; whitespace around the number is allowed.
#pragma once

#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace skyreg {

// Removes leading and trailing ASCII whitespace.
std::string_view Trim(std::string_view text);

// Parses a whole field as a double / integer; throws InputError(what + ...) otherwise.
double ParseDouble(std::string_view text, std::string_view what);
long long ParseInt(std::string_view text, std::string_view what);

// True when the field is empty or only whitespace (an absent value in fixed-width catalogues).
bool IsBlank(std::string_view text);

// Splits on `sep` (no trimming, empty fields kept).
std::vector<std::string> Split(std::string_view text, char sep);

// Parses "a,b,c" into exactly `count` doubles; throws InputError naming `what` otherwise.
std::vector<double> ParseDoubleList(std::string_view text, size_t count, std::string_view what);

// True when `text` is well-formed UTF-8 (no overlong forms, surrogates or code points past
// U+10FFFF): what a JSON string must be (nlohmann's dump() throws on anything else).
bool IsValidUtf8(std::string_view text);
// The bytes as lower-case hex ("ab\xff" -> "6162ff"), and back (nullopt for text that is not an
// even number of hex digits). A lossless JSON form of a file name that is not UTF-8.
std::string HexBytes(std::string_view bytes);
std::optional<std::string> BytesFromHex(std::string_view hex);

}  // namespace skyreg
