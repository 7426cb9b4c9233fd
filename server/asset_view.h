// An asset row with its JSON fields decoded: what GetAsset, ListAssets and
// Embed report.
#pragma once

#include "base/status.h"
#include "core/watermark.h"
#include "storage/escrow.h"

namespace pointmark::server {

struct AssetView {
  storage::Asset asset;
  WatermarkParams params;
  Distortion distortion;
  int patches = 0;  // patches of its record
};

// Decodes `asset` and counts its patches, inside the caller's transaction.
Result<AssetView> LoadAssetView(storage::Tx& tx, storage::Asset asset);

}  // namespace pointmark::server
