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

Result<RegistrationMode> ParseRegistrationMode(const std::string& name) {
  if (name == "auto") return RegistrationMode::kAuto;
  if (name == "pca") return RegistrationMode::kPca;
  if (name == "icp") return RegistrationMode::kIcp;
  if (name == "affine") return RegistrationMode::kAffine;
  if (name == "none") return RegistrationMode::kNone;
  return InvalidArgument("registration '" + name + "' is not one of auto, pca, icp, affine, none");
}

Result<PrngMode> ParsePrngMode(const std::string& name) {
  if (name == "keyed") return PrngMode::kKeyed;
  if (name == "paper") return PrngMode::kPaper;
  return InvalidArgument("prng '" + name + "' is not one of keyed, paper");
}

}  // namespace pointmark::lab
