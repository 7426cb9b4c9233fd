#include "lab/local_report.h"

#include <chrono>
#include <filesystem>

#include "core/io/cloud_io.h"
#include "core/report_json.h"
#include "evidence/claim_payload.h"
#include "evidence/ed25519.h"
#include "evidence/report_html.h"
#include "report/claim_views.h"

namespace pointmark::lab {
namespace {

using nlohmann::json;

Result<std::string> FileSha256(const std::string& path) {
  PM_ASSIGN_OR_RETURN(std::string bytes, ReadFileToString(path));
  return evidence::Sha256Hex(bytes);
}

std::string BaseName(const std::string& path) {
  return std::filesystem::path(path).filename().string();
}

}  // namespace

Status WriteLocalReport(const LocalReportInput& in, const std::string& out_path) {
  PM_ASSIGN_OR_RETURN(std::string original_sha, FileSha256(in.original_path));
  PM_ASSIGN_OR_RETURN(std::string suspect_sha, FileSha256(in.suspect_path));
  PM_ASSIGN_OR_RETURN(json views,
                      report::ViewsOf(report::SampleOriginal(*in.original, in.record->patches),
                                      *in.suspect, *in.report));
  const int64_t now_us = std::chrono::duration_cast<std::chrono::microseconds>(
                             std::chrono::system_clock::now().time_since_epoch())
                             .count();
  const json payload{{"format", std::string(evidence::kClaimFormat)},
                     {"signed", false},
                     {"claim",
                      {{"id", ""},
                       {"kind", "verify"},
                       {"created_at", evidence::Rfc3339Micros(now_us)},
                       {"caller", ""},
                       {"issuer", "pointmark-lab"},
                       {"audit", nullptr},
                       {"evidence_key", nullptr}}},
                     {"decision", in.report->present ? "present" : "absent"},
                     {"p_threshold", JsonNumber(in.p_threshold)},
                     {"asset",
                      {{"id", ""},
                       {"name", BaseName(in.original_path)},
                       {"recipient", ""},
                       {"original_sha256", original_sha},
                       {"marked_sha256", ""},
                       {"original_points", in.original->size()},
                       {"key_name", BaseName(in.key_path)},
                       {"key_version", 0},
                       {"params", ParamsToJson(in.record->params)}}},
                     {"suspect",
                      {{"name", BaseName(in.suspect_path)},
                       {"sha256", suspect_sha},
                       {"points", in.suspect->size()}}},
                     {"result", VerifyReportToJson(*in.report)},
                     {"views", views}};
  PM_ASSIGN_OR_RETURN(std::string html,
                      evidence::RenderReportHtml(evidence::CanonicalJson(payload), std::nullopt));
  return WriteStringToFile(out_path, html);
}

}  // namespace pointmark::lab
