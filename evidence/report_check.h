// Offline check of a claim report (`pointmark claims check`): the signature
// over the embedded payload verifies under the given public key, and the
// page is exactly what that payload renders to, so no value a reader sees
// was changed either. Needs no server. Thread-safe.
#pragma once

#include <string>
#include <string_view>

#include "base/status.h"
#include "evidence/report_html.h"

namespace pointmark::evidence {

struct ReportCheck {
  bool authentic = false;  // signature valid and page unchanged
  std::string problem;     // why not, when !authentic
  std::string claim_id;
  std::string decision;
  int64_t key_version = 0;
};

// kInvalidArgument (exit 3) when `html` is not a report or was cut short;
// otherwise a ReportCheck, authentic or not (exit 0 or 1). `public_key` is
// 32 raw bytes.
Result<ReportCheck> CheckReport(std::string_view html, std::string_view public_key);

}  // namespace pointmark::evidence
