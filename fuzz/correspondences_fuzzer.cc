// Fuzz target: correspondence files (ParseCorrespondences) and the affine fit
// they feed. Property: what parses is finite, prints back in the documented
// format and parses again to the same values; the fit of any parsed set
// either fails with a Status or gives a finite map.
#include <charconv>
#include <string>

#include "core/extract/registration.h"
#include "fuzz/fuzz_check.h"

namespace {

std::string Print(const std::vector<pointmark::Correspondence>& pairs) {
  std::string text;
  char buf[64];
  for (const auto& pair : pairs) {
    for (const Eigen::Vector3d* p : {&pair.original, &pair.suspect}) {
      for (int i = 0; i < 3; ++i) {
        // Shortest text that reads back to the same double.
        const auto result = std::to_chars(buf, buf + sizeof buf, (*p)[i]);
        text.append(buf, result.ptr);
        text.push_back(' ');
      }
    }
    text.push_back('\n');
  }
  return text;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace pointmark;
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  Result<std::vector<Correspondence>> pairs = ParseCorrespondences(text);
  if (!pairs.ok()) {
    // Errors name the line, and stay short whatever the input holds.
    PM_FUZZ_CHECK(pairs.status().message().rfind("line ", 0) == 0);
    PM_FUZZ_CHECK(pairs.status().message().size() <= pointmark::fuzz::kMaxMessageBytes);
    return 0;
  }
  for (const Correspondence& c : *pairs) {
    PM_FUZZ_CHECK(c.original.allFinite() && c.suspect.allFinite());
  }
  Result<std::vector<Correspondence>> again = ParseCorrespondences(Print(*pairs));
  PM_FUZZ_CHECK(again.ok());
  PM_FUZZ_CHECK(again->size() == pairs->size());
  for (size_t i = 0; i < pairs->size(); ++i) {
    PM_FUZZ_CHECK((*again)[i].original == (*pairs)[i].original);
    PM_FUZZ_CHECK((*again)[i].suspect == (*pairs)[i].suspect);
  }
  if (pairs->size() <= 10'000) {
    Result<AffineTransform> fit = FitAffine(*pairs);
    if (fit.ok()) PM_FUZZ_CHECK(fit->linear.allFinite() && fit->translation.allFinite());
  }
  return 0;
}
