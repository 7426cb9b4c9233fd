// Base64 (RFC 4648 section 4, with padding) for what a report embeds: the
// payload, the signature, the pictures' points. Decoding is strict (whole
// quads, padding only at the end, zero padding bits), so one text has one
// meaning. Thread-safe.
#pragma once

#include <string>
#include <string_view>

#include "base/status.h"

namespace pointmark::evidence {

std::string Base64Encode(std::string_view raw);
// kInvalidArgument "WHAT: not valid base64 (why)".
Result<std::string> Base64Decode(std::string_view text, std::string_view what = "base64");

}  // namespace pointmark::evidence
