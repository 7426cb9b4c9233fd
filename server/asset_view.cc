#include "server/asset_view.h"

#include "core/report_json.h"

namespace pointmark::server {
namespace {

// Rows are written by us, so a bad one is corruption, not caller input.
template <typename T, typename Parse>
Result<T> ParseStored(const std::string& text, std::string_view what, Parse parse) {
  Result<nlohmann::json> doc = ParseJsonObject(text);
  Result<T> value = doc.ok() ? parse(*doc) : Result<T>(doc.status());
  if (!value.ok()) return DataLoss("stored " + std::string(what) + ": " + value.status().message());
  return value;
}

}  // namespace

Result<AssetView> LoadAssetView(storage::Tx& tx, storage::Asset asset) {
  AssetView view;
  PM_ASSIGN_OR_RETURN(view.params,
                      ParseStored<WatermarkParams>(asset.params_json, "params", ParamsFromJson));
  PM_ASSIGN_OR_RETURN(view.distortion, ParseStored<Distortion>(asset.distortion_json, "distortion",
                                                               DistortionFromJson));
  if (asset.patch_count.has_value()) {
    view.patches = static_cast<int>(*asset.patch_count);
  } else {  // marked before schema v5, when every patch had a cache row
    PM_ASSIGN_OR_RETURN(auto cache, tx.assets().ListPatchCache(asset.id));
    view.patches = static_cast<int>(cache.size());
  }
  view.asset = std::move(asset);
  return view;
}

}  // namespace pointmark::server
