// skyreg/serve/multipart_stream.h: a multipart/form-data body (RFC 7578) parsed as it arrives.
//
// Why not cpp-httplib's own parser: Debian's libcpp-httplib 0.11.4 spends ~35 ms of CPU per
// 24 MB upload in it (its buffer is searched and shifted per 4 kB read; measured with
// tools/latency_bench.py's frame, docs/serve.md), more than receiving and storing the bytes. This
// one finds the delimiter with std::string_view::find over each piece and hands the part's bytes
// on without copying them more than once.
// Body grammar handled: an optional preamble, then parts each starting with "--BOUNDARY",
// optional spaces/tabs, CRLF, header lines ending with an empty line, the data; the data ends at
// CRLF "--BOUNDARY"; "--BOUNDARY--" ends the body (an epilogue after it is ignored).
// Part headers: only Content-Disposition's `name` and `filename` parameters are read (quoted:
// the bytes between the quotes, as sent; or a bare token); at most 16 kB of headers per part.
// Failure: Feed() returns false (and error() says why) on a malformed body; nothing throws.
#pragma once

#include <cstddef>
#include <functional>
#include <string>
#include <string_view>

namespace skyreg {

class MultipartStream {
 public:
  struct PartHeader {
    std::string name;      // Content-Disposition name=
    std::string filename;  // Content-Disposition filename= (empty when absent)
  };
  using OnPart = std::function<void(const PartHeader&)>;
  using OnData = std::function<void(const char* data, size_t n)>;

  MultipartStream(std::string boundary, OnPart on_part, OnData on_data);

  // Consumes the next bytes of the body; false when the body is malformed.
  bool Feed(const char* data, size_t n);
  // The closing delimiter was seen.
  bool finished() const { return state_ == State::kDone; }
  const std::string& error() const { return error_; }

  // The boundary parameter of a Content-Type "multipart/form-data; boundary=..." (quoted or
  // not); empty when there is none or it is not 1..70 characters (RFC 2046).
  static std::string BoundaryOf(std::string_view content_type);

 private:
  enum class State { kPreamble, kAfterDelimiter, kHeaders, kData, kDone };
  bool Fail(const std::string& why);
  bool ParseHeaders(std::string_view block);

  std::string delimiter_;  // CRLF "--" boundary
  OnPart on_part_;
  OnData on_data_;
  State state_ = State::kPreamble;
  std::string buffer_;  // bytes received and not yet consumed
  std::string error_;
};

}  // namespace skyreg
