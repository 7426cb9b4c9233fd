#include "core/io/cloud_format.h"

#include <string>

namespace pointmark {
namespace {

bool EndsWithNoCase(std::string_view s, std::string_view suffix) {
  if (s.size() < suffix.size()) return false;
  s = s.substr(s.size() - suffix.size());
  for (size_t i = 0; i < s.size(); ++i) {
    const char c = s[i] >= 'A' && s[i] <= 'Z' ? static_cast<char>(s[i] - 'A' + 'a') : s[i];
    if (c != suffix[i]) return false;
  }
  return true;
}

}  // namespace

std::string_view CloudFormatName(CloudFormat format) {
  switch (format) {
    case CloudFormat::kPly:
      return "ply";
    case CloudFormat::kXyz:
      return "xyz";
    case CloudFormat::kPcd:
      return "pcd";
  }
  return "unknown";
}

Result<CloudFormat> ParseCloudFormat(std::string_view name) {
  if (name == "ply") return CloudFormat::kPly;
  if (name == "xyz" || name == "txt") return CloudFormat::kXyz;
  if (name == "pcd") return CloudFormat::kPcd;
  return InvalidArgument("unknown format '" + std::string(name) +
                         "': expected ply, xyz, pcd or empty (detect)");
}

CloudFormat DetectCloudFormat(std::string_view file_name, std::string_view head) {
  if (EndsWithNoCase(file_name, ".ply")) return CloudFormat::kPly;
  if (EndsWithNoCase(file_name, ".pcd")) return CloudFormat::kPcd;
  if (EndsWithNoCase(file_name, ".xyz") || EndsWithNoCase(file_name, ".txt"))
    return CloudFormat::kXyz;
  if (head.starts_with("ply\n") || head.starts_with("ply\r\n")) return CloudFormat::kPly;
  if (head.starts_with("# .PCD") || head.starts_with("VERSION")) return CloudFormat::kPcd;
  return CloudFormat::kXyz;
}

Result<CloudFormat> ResolveCloudFormat(std::string_view name, std::string_view file_name,
                                       std::string_view bytes) {
  if (name.empty()) return DetectCloudFormat(file_name, bytes.substr(0, 64));
  return ParseCloudFormat(name);
}

}  // namespace pointmark
