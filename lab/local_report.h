// `pointmark-lab verify --report FILE.html`: the claim report of a local
// verify, unsigned (no escrow, no evidence key) and saying so on the page.
// The same page as the server's (evidence/report_html.h), from the same
// payload format, with the claim fields a local run does not have left empty.
#pragma once

#include <string>

#include "base/status.h"
#include "core/geometry/point_cloud.h"
#include "core/watermark.h"

namespace pointmark::lab {

struct LocalReportInput {
  std::string original_path;  // its bytes are hashed; its name is shown
  std::string suspect_path;
  std::string key_path;  // shown by name only, never read here
  const PointCloud* original = nullptr;
  const PointCloud* suspect = nullptr;
  const EmbedRecord* record = nullptr;
  const VerifyReport* report = nullptr;
  double p_threshold = 1e-6;
};

// Builds the unsigned payload, renders the page and writes it to `out_path`
// (kInvalidArgument/kNotFound naming the file when it cannot be read or
// written).
Status WriteLocalReport(const LocalReportInput& in, const std::string& out_path);

}  // namespace pointmark::lab
