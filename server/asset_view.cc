#include "server/asset_view.h"

#include "server/asset_json.h"

namespace pointmark::server {

Result<AssetView> LoadAssetView(storage::Tx& tx, storage::Asset asset) {
  AssetView view;
  PM_ASSIGN_OR_RETURN(view.params, ParamsFromJson(asset.params_json));
  PM_ASSIGN_OR_RETURN(view.distortion, DistortionFromJson(asset.distortion_json));
  PM_ASSIGN_OR_RETURN(auto cache, tx.assets().ListPatchCache(asset.id));
  view.patches = static_cast<int>(cache.size());
  view.asset = std::move(asset);
  return view;
}

}  // namespace pointmark::server
