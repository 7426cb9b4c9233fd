#include "lab/lab_io.h"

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

}  // namespace pointmark::lab
