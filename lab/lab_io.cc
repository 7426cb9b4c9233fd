#include "lab/lab_io.h"

#include <sys/stat.h>
#include <cstdio>

#include "core/record_io.h"
#include "core/watermark.h"

namespace pointmark::lab {

Result<SecretKey> ReadKeyFile(const std::string& path) {
  PM_ASSIGN_OR_RETURN(std::string key, ReadFileToString(path));
  if (key.empty()) return InvalidArgument("key file " + path + " is empty");
  return key;
}

Status WriteCloud(const std::string& path, const PointCloud& cloud, const CloudFile& source,
                  bool same_order) {
  if (same_order && cloud.size() == source.cloud().size()) {
    PM_ASSIGN_OR_RETURN(std::string bytes, source.Serialize(cloud));
    return WriteStringToFile(path, bytes);
  }
  PM_ASSIGN_OR_RETURN(std::string bytes, SerializeNewCloud(cloud, DetectCloudFormat(path, "")));
  return WriteStringToFile(path, bytes);
}

std::string FeaturesPath(const std::string& record_path) { return record_path + ".features"; }

Result<std::string> SerializedFeaturesOf(const PointCloud& original, int threads) {
  PM_ASSIGN_OR_RETURN(OriginalFeatures features,
                      ComputeEscrowedFeatures(original.positions, threads));
  return SerializeFeatures(features, GlobalRegistrationOptions());
}

Status WriteFeaturesFile(const std::string& record_path, const std::string& features) {
  const std::string path = FeaturesPath(record_path);
  const std::string partial = path + ".partial";
  Status s = WriteStringToFile(partial, features);
  if (s.ok() && std::rename(partial.c_str(), path.c_str()) != 0) {
    s = Internal("cannot rename " + partial + " to " + path);
  }
  if (!s.ok()) std::remove(partial.c_str());
  return s;
}

Result<std::optional<OriginalFeatures>> ReadFeaturesFile(const std::string& record_path) {
  const std::string path = FeaturesPath(record_path);
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0) return std::optional<OriginalFeatures>();
  PM_ASSIGN_OR_RETURN(std::string bytes, ReadFileToString(path));
  Result<OriginalFeatures> features = ParseFeatures(bytes, GlobalRegistrationOptions());
  if (features.status().code() == StatusCode::kFailedPrecondition) {
    return std::optional<OriginalFeatures>();
  }
  if (!features.ok()) return features.status().WithContext(path);
  return std::optional<OriginalFeatures>(std::move(features).value());
}

}  // namespace pointmark::lab
