// The decision statistics of extraction (docs/method.md extraction steps 4-5)
// and their calibrated false-alarm probabilities.
//
// Null hypothesis H0: the suspect does not carry this watermark. Under H0 the
// chip values s_j do not depend on the key, so the key's chip signs
// b_j = p_j * (2 M_j - 1) are independent fair +-1 signs with respect to them.
// All functions are pure and thread-safe.
#pragma once

#include <cstdint>
#include <vector>

namespace pointmark {

struct PatchStatistics {
  double correlation = 0;  // C = #{i : W~_i = W_i} / w; a tie S_i = 0 is an erasure
  int erasures = 0;
  // Matched filter z = sum_j b_j s_j / sqrt(sum_j s_j^2): mean 0, variance 1
  // under H0 (exactly, given |s|), large and positive when marked.
  double z = 0;
  bool has_signal = false;  // false when every s_j is 0 (nothing to test)
  // S_i = sum over bit i's chips of p_j s_j, divided by sqrt(sum_j s_j^2) so
  // that patches of any scale add with equal weight (pooled decoding [ours]).
  std::vector<double> scaled_counters;
};

// `s` holds s_j (j = 0..m-1), `signs` the p_j, `bits` W_1..W_w; chip j
// carries bit j mod w (the paper's M_j = W_{((j-1) mod w) + 1}).
PatchStatistics ComputePatchStatistics(const std::vector<double>& s,
                                       const std::vector<int8_t>& signs,
                                       const std::vector<uint8_t>& bits);

// Share of the w bits whose counter agrees in sign with W_i (a counter of 0
// is an erasure and does not agree): C for per-patch counters, c_pooled for
// their sums over patches. `counters` and `bits` have the same length.
double MatchedShare(const std::vector<double>& counters, const std::vector<uint8_t>& bits);

// P(Z >= z) for a standard normal Z.
double NormalUpperTail(double z);
// log10 P(Z >= z), accurate where the tail underflows (z > 38).
double NormalUpperTailLog10(double z);

struct CombinedDecision {
  double p_value = 1;        // calibrated, corrected for the patches tested
  double p_value_bound = 1;  // distribution-free upper bound (Hoeffding)
  double combined_z = 0;     // Stouffer: sum z_k / sqrt(K)
  // log10 of p_value, finite even when p_value underflows to 0.
  double log10_p_value = 0;
};

// Combines per-patch z-scores of K tested patches into one false-alarm
// probability [ours]: the smaller of the Sidak-corrected best patch
// (1 - (1 - min_k p_k)^K, for watermarks that survive in few patches) and the
// Stouffer combination (for signal spread thinly over many), doubled
// (Bonferroni over the two tests). The bound replaces each normal tail by
// Hoeffding's exp(-z^2/2), valid for any |s| under H0. K = 0 gives p = 1.
CombinedDecision CombinePatchScores(const std::vector<double>& z_scores);

// A p-value `p` (with its log10, finite where p underflows) of the best of
// `n` independent tests, corrected for having chosen among them (Sidak):
// p_corrected = 1 - (1 - p)^n, computed as -expm1(n * log1p(-p)); its log10
// is log10 p + log10 n where p_corrected is below the normal doubles (the
// relative error is about n p there). n <= 1 leaves p unchanged.
struct CorrectedPValue {
  double p_value = 1;
  double log10_p_value = 0;
};
CorrectedPValue SidakCorrection(double p_value, double log10_p_value, int64_t n);

}  // namespace pointmark
