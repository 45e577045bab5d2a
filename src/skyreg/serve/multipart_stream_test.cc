// Tests of skyreg/serve/multipart_stream.h against bodies written out by hand per RFC 7578 /
// RFC 2046 (the parts known before encoding), fed in every piece size.
#include "skyreg/serve/multipart_stream.h"

#include <gtest/gtest.h>

#include <string>
#include <vector>

namespace skyreg {
namespace {

struct Parsed {
  std::vector<MultipartStream::PartHeader> headers;
  std::vector<std::string> data;
  bool ok = true;
  bool finished = false;
};

// Feeds `body` in pieces of `piece` bytes (0: all at once).
Parsed Parse(const std::string& boundary, const std::string& body, size_t piece) {
  Parsed p;
  MultipartStream stream(
      boundary,
      [&p](const MultipartStream::PartHeader& h) {
        p.headers.push_back(h);
        p.data.emplace_back();
      },
      [&p](const char* data, size_t n) {
        ASSERT_FALSE(p.data.empty()) << "data before any part";
        p.data.back().append(data, n);
      });
  const size_t step = piece == 0 ? body.size() : piece;
  for (size_t i = 0; i < body.size() && p.ok; i += step)
    p.ok = stream.Feed(body.data() + i, std::min(step, body.size() - i));
  p.finished = stream.finished();
  return p;
}

// A file part whose bytes hold beginnings of the delimiter (never all of it: RFC 2046 has the
// sender choose a boundary absent from the data), CRs and NULs.
std::string TrickyBytes() {
  std::string bytes = "SIMPLE  =\r\n--XyY\r\n-XyZ --XyZ\r\r\n--X\n--XyZ\r--XyZ";
  for (int i = 0; i < 300; ++i) bytes += static_cast<char>((i * 37) % 256);
  bytes += "\r\n--Xy";
  return bytes;
}

TEST(MultipartStream, TwoPartsInEveryPieceSize) {
  const std::string file = TrickyBytes();
  const std::string body =
      "--XyZ\r\nContent-Disposition: form-data; name=\"request-json\"\r\n\r\n{\"session\": "
      "\"k\"}\r\n"
      "--XyZ\r\ncontent-disposition: form-data; name=\"file\"; filename=\"..\\\\a \\\"b.fits\"\r\n"
      "Content-Type: application/octet-stream\r\n\r\n" +
      file + "\r\n--XyZ--\r\n";
  for (size_t piece : {size_t{0},
                       size_t{1},
                       size_t{2},
                       size_t{3},
                       size_t{5},
                       size_t{7},
                       size_t{64},
                       size_t{4096}}) {
    const Parsed p = Parse("XyZ", body, piece);
    ASSERT_TRUE(p.ok) << "piece " << piece;
    EXPECT_TRUE(p.finished) << "piece " << piece;
    ASSERT_EQ(p.headers.size(), 2u) << "piece " << piece;
    EXPECT_EQ(p.headers[0].name, "request-json");
    EXPECT_EQ(p.headers[0].filename, "");
    EXPECT_EQ(p.data[0], "{\"session\": \"k\"}");
    EXPECT_EQ(p.headers[1].name, "file");
    // The bytes between the quotes as sent (no unescaping): up to the first quote.
    EXPECT_EQ(p.headers[1].filename, "..\\\\a \\");
    EXPECT_EQ(p.data[1], file) << "piece " << piece;
  }
}

TEST(MultipartStream, PreambleEpiloguePaddingAndEmptyPart) {
  const std::string body =
      "this is a preamble\r\n--b  \t\r\nContent-Disposition: form-data; "
      "name=x\r\n\r\n\r\n--b\r\n\r\nno headers\r\n"
      "--b-- epilogue\r\n--b\r\nContent-Disposition: form-data; name=\"late\"\r\n\r\nignored";
  const Parsed p = Parse("b", body, 1);
  ASSERT_TRUE(p.ok);
  EXPECT_TRUE(p.finished);
  ASSERT_EQ(p.headers.size(), 2u);
  EXPECT_EQ(p.headers[0].name, "x");
  EXPECT_EQ(p.data[0], "");
  EXPECT_EQ(p.headers[1].name, "");
  EXPECT_EQ(p.data[1], "no headers");
}

TEST(MultipartStream, CutOffAndMalformedBodies) {
  const std::string start = "--b\r\nContent-Disposition: form-data; name=\"file\"\r\n\r\nabc";
  Parsed p = Parse("b", start, 0);
  EXPECT_TRUE(p.ok);
  EXPECT_FALSE(p.finished);  // no closing delimiter: the caller reports a cut-off body

  p = Parse("b", "--bX\r\n\r\ndata\r\n--b--", 0);
  EXPECT_FALSE(p.ok);  // a boundary followed by neither CRLF nor "--"

  p = Parse("b", "--b\r\nX-Long: " + std::string(20000, 'a') + "\r\n\r\nd\r\n--b--", 1000);
  EXPECT_FALSE(p.ok);  // part headers over 16 kB

  p = Parse("b", "--b\r\nno colon here\r\n\r\nd\r\n--b--", 0);
  EXPECT_FALSE(p.ok);
}

TEST(MultipartStream, BoundaryOfContentType) {
  EXPECT_EQ(MultipartStream::BoundaryOf("multipart/form-data; boundary=abc123"), "abc123");
  EXPECT_EQ(MultipartStream::BoundaryOf("Multipart/Form-Data; charset=utf-8; boundary=\"a b;c\""),
            "a b;c");
  EXPECT_EQ(MultipartStream::BoundaryOf("multipart/form-data; boundary=abc; other=1"), "abc");
  EXPECT_EQ(MultipartStream::BoundaryOf("application/x-www-form-urlencoded; boundary=abc"), "");
  EXPECT_EQ(MultipartStream::BoundaryOf("multipart/form-data"), "");
  EXPECT_EQ(MultipartStream::BoundaryOf("multipart/form-data; boundary=" + std::string(71, 'x')),
            "");
}

}  // namespace
}  // namespace skyreg
