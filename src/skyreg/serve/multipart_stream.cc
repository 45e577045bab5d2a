// skyreg/serve/multipart_stream.cc: see multipart_stream.h.
#include "skyreg/serve/multipart_stream.h"

#include <algorithm>
#include <cctype>
#include <utility>

namespace skyreg {

namespace {

constexpr size_t kMaxHeaderBytes = 16 * 1024;

std::string Lower(std::string_view s) {
  std::string out(s);
  for (char& c : out) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return out;
}

std::string_view Trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t')) s.remove_suffix(1);
  return s;
}

// The parameters of a header value ("form-data; name="file"; filename="a.fits""): key (lower
// case) -> value (the bytes between the quotes, or the bare token).
template <typename Visit>
void ForEachParameter(std::string_view value, Visit visit) {
  size_t i = 0;
  while (i < value.size()) {
    const size_t semi = value.find(';', i);
    if (semi == std::string_view::npos) return;
    i = semi + 1;
    while (i < value.size() && (value[i] == ' ' || value[i] == '\t')) ++i;
    const size_t eq = value.find('=', i);
    if (eq == std::string_view::npos) return;
    const std::string key = Lower(Trim(value.substr(i, eq - i)));
    i = eq + 1;
    std::string_view v;
    if (i < value.size() && value[i] == '"') {
      const size_t close = value.find('"', i + 1);
      if (close == std::string_view::npos) return;  // an unterminated quote: no more parameters
      v = value.substr(i + 1, close - i - 1);
      i = close + 1;
    } else {
      const size_t end = std::min(value.find(';', i), value.size());
      v = Trim(value.substr(i, end - i));
      i = end;
    }
    visit(key, v);
  }
}

}  // namespace

MultipartStream::MultipartStream(std::string boundary, OnPart on_part, OnData on_data)
    : delimiter_("\r\n--" + boundary), on_part_(std::move(on_part)), on_data_(std::move(on_data)) {
  // The first delimiter opens the body without a CRLF before it: seeded, so one search serves.
  buffer_ = "\r\n";
}

bool MultipartStream::Fail(const std::string& why) {
  error_ = why;
  return false;
}

bool MultipartStream::ParseHeaders(std::string_view block) {
  PartHeader header;
  size_t i = 0;
  while (i <= block.size()) {
    const size_t end = std::min(block.find("\r\n", i), block.size());
    const std::string_view line = block.substr(i, end - i);
    i = end + 2;
    const size_t colon = line.find(':');
    if (colon == std::string_view::npos) {
      if (Trim(line).empty()) continue;
      return Fail("multipart: a part header line without ':'");
    }
    if (Lower(Trim(line.substr(0, colon))) != "content-disposition") continue;
    ForEachParameter(line.substr(colon + 1),
                     [&header](const std::string& key, std::string_view value) {
                       if (key == "name") header.name = std::string(value);
                       if (key == "filename") header.filename = std::string(value);
                     });
  }
  on_part_(header);
  return true;
}

bool MultipartStream::Feed(const char* data, size_t n) {
  if (!error_.empty()) return false;
  if (state_ == State::kDone) return true;  // the epilogue
  buffer_.append(data, n);
  const std::string_view buf(buffer_);
  size_t pos = 0;
  bool more = true;
  while (more) {
    switch (state_) {
      case State::kPreamble: {
        const size_t at = buf.find(delimiter_, pos);
        if (at == std::string_view::npos) {
          // Dropped, but the last bytes may begin the delimiter.
          pos = std::max(pos, buf.size() - std::min(buf.size(), delimiter_.size() - 1));
          more = false;
          break;
        }
        pos = at + delimiter_.size();
        state_ = State::kAfterDelimiter;
        break;
      }
      case State::kAfterDelimiter: {
        while (pos < buf.size() && (buf[pos] == ' ' || buf[pos] == '\t'))
          ++pos;  // transport padding
        if (buf.size() - pos < 2) {
          more = false;
          break;
        }
        if (buf.compare(pos, 2, "--") == 0) {
          state_ = State::kDone;
          pos = buf.size();
          more = false;
          break;
        }
        if (buf.compare(pos, 2, "\r\n") != 0)
          return Fail("multipart: a boundary not followed by CRLF or '--'");
        pos += 2;
        state_ = State::kHeaders;
        break;
      }
      case State::kHeaders: {
        if (buf.size() - pos >= 2 && buf.compare(pos, 2, "\r\n") == 0) {  // a part without headers
          if (!ParseHeaders({})) return false;
          pos += 2;
          state_ = State::kData;
          break;
        }
        const size_t end = buf.find("\r\n\r\n", pos);
        if (end == std::string_view::npos) {
          if (buf.size() - pos > kMaxHeaderBytes)
            return Fail("multipart: part headers longer than 16 kB");
          more = false;
          break;
        }
        if (end - pos > kMaxHeaderBytes) return Fail("multipart: part headers longer than 16 kB");
        if (!ParseHeaders(buf.substr(pos, end - pos))) return false;
        pos = end + 4;
        state_ = State::kData;
        break;
      }
      case State::kData: {
        const size_t at = buf.find(delimiter_, pos);
        if (at == std::string_view::npos) {
          // Everything but what may be the start of the delimiter is the part's.
          const size_t keep = delimiter_.size() - 1;
          if (buf.size() - pos > keep) {
            const size_t emit = buf.size() - pos - keep;
            on_data_(buf.data() + pos, emit);
            pos += emit;
          }
          more = false;
          break;
        }
        if (at > pos) on_data_(buf.data() + pos, at - pos);
        pos = at + delimiter_.size();
        state_ = State::kAfterDelimiter;
        break;
      }
      case State::kDone:
        pos = buf.size();
        more = false;
        break;
    }
  }
  buffer_.erase(0, pos);
  return true;
}

std::string MultipartStream::BoundaryOf(std::string_view content_type) {
  const std::string lower = Lower(content_type);
  if (lower.rfind("multipart/form-data", 0) != 0) return "";
  std::string boundary;
  ForEachParameter(content_type, [&boundary](const std::string& key, std::string_view value) {
    if (key == "boundary") boundary = std::string(value);
  });
  if (boundary.empty() || boundary.size() > 70) return "";
  return boundary;
}

}  // namespace skyreg
