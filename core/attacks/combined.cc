// The paper's combined attack (Figure 16): removal, crop, noise, affine.
#include "core/attacks/attack_internal.h"
#include "core/attacks/attacks.h"

namespace pointmark {

namespace {

// The step's result, or its error prefixed with the step's name.
Result<PointCloud> Step(const char* name, Result<PointCloud> result) {
  if (!result.ok()) return result.status().WithContext(name);
  return result;
}

}  // namespace

Result<PointCloud> CombinedAttack(const PointCloud& cloud, const CombinedAttackOptions& options) {
  using attack_internal::CheckRange;
  using attack_internal::DeriveSeed;
  // Checked up front under the combined attack's own names.
  PM_RETURN_IF_ERROR(CheckRange("removal_percent", options.removal_percent, 0, 100, true));
  PM_RETURN_IF_ERROR(CheckRange("crop_percent", options.crop_percent, 0, 100, true));
  PM_RETURN_IF_ERROR(CheckRange("noise_intensity", options.noise_intensity, 0, 1));
  PM_RETURN_IF_ERROR(CheckRange("affine_magnitude", options.affine_magnitude, 0, 0.25));

  PM_ASSIGN_OR_RETURN(
      PointCloud reduced,
      Step("removal", RemoveRandomPoints(cloud, {.percent = options.removal_percent,
                                                 .seed = DeriveSeed(options.seed, 0)})));
  PM_ASSIGN_OR_RETURN(PointCloud cropped,
                      Step("crop", CropHalfSpace(reduced, {.direction = options.crop_direction,
                                                           .percent = options.crop_percent})));
  PM_ASSIGN_OR_RETURN(
      PointCloud noisy,
      Step("noise", AddUniformNoise(cropped, {.intensity = options.noise_intensity,
                                              .seed = DeriveSeed(options.seed, 1)})));
  PM_ASSIGN_OR_RETURN(const AffineOptions affine,
                      RandomAffine(DeriveSeed(options.seed, 2), options.affine_magnitude));
  return Step("affine", ApplyAffine(noisy, affine));
}

}  // namespace pointmark
