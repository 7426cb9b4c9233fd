#include "core/extract/detection.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace pointmark {
namespace {

// 1 - (1 - p)^k without cancellation for tiny p.
double SidakCorrect(double p, double k) {
  if (p >= 1) return 1;
  return -std::expm1(k * std::log1p(-p));
}

double HoeffdingTail(double z) { return z <= 0 ? 1.0 : std::exp(-0.5 * z * z); }

}  // namespace

double NormalUpperTail(double z) { return 0.5 * std::erfc(z / std::sqrt(2.0)); }

double NormalUpperTailLog10(double z) {
  if (z < 30) return std::log10(NormalUpperTail(z));
  // Mills-ratio expansion: tail = phi(z) / z * (1 - 1/z^2 + 3/z^4 - ...).
  const double z2 = z * z;
  const double ln =
      -0.5 * z2 - std::log(z) - 0.5 * std::log(2 * M_PI) + std::log1p(-1 / z2 + 3 / (z2 * z2));
  return ln / std::log(10.0);
}

PatchStatistics ComputePatchStatistics(const std::vector<double>& s,
                                       const std::vector<int8_t>& signs,
                                       const std::vector<uint8_t>& bits) {
  PatchStatistics out;
  const size_t w = bits.size();
  std::vector<double> counters(w, 0.0);
  double dot = 0, energy = 0;
  for (size_t j = 0; j < s.size(); ++j) {
    const size_t bit = j % w;
    counters[bit] += signs[j] * s[j];
    const double b = signs[j] * (bits[bit] ? 1.0 : -1.0);
    dot += b * s[j];
    energy += s[j] * s[j];
  }
  for (size_t i = 0; i < w; ++i) out.erasures += counters[i] == 0;
  out.correlation = MatchedShare(counters, bits);
  out.has_signal = energy > 0;
  out.z = out.has_signal ? dot / std::sqrt(energy) : 0.0;
  const double scale = out.has_signal ? 1.0 / std::sqrt(energy) : 0.0;
  out.scaled_counters.resize(w);
  for (size_t i = 0; i < w; ++i) out.scaled_counters[i] = counters[i] * scale;
  return out;
}

double MatchedShare(const std::vector<double>& counters, const std::vector<uint8_t>& bits) {
  if (bits.empty()) return 0.0;
  int matched = 0;
  for (size_t i = 0; i < bits.size(); ++i) {
    matched += counters[i] != 0 && (counters[i] > 0) == (bits[i] == 1);
  }
  return static_cast<double>(matched) / static_cast<double>(bits.size());
}

CombinedDecision CombinePatchScores(const std::vector<double>& z_scores) {
  CombinedDecision out;
  if (z_scores.empty()) return out;
  const double k = static_cast<double>(z_scores.size());
  double sum = 0, best = -INFINITY;
  for (double z : z_scores) {
    sum += z;
    best = std::max(best, z);
  }
  out.combined_z = sum / std::sqrt(k);
  const double p_best = SidakCorrect(NormalUpperTail(best), k);
  const double p_sum = NormalUpperTail(out.combined_z);
  out.p_value = std::min(1.0, 2 * std::min(p_best, p_sum));
  // Sidak's 1 - (1 - p)^K is K p to first order once p is tiny.
  const double log_best = NormalUpperTailLog10(best) + std::log10(k);
  const double log_sum = NormalUpperTailLog10(out.combined_z);
  out.log10_p_value = out.p_value > 1e-290 ? std::log10(out.p_value)
                                           : std::log10(2.0) + std::min(log_best, log_sum);
  const double b_best = SidakCorrect(HoeffdingTail(best), k);
  const double b_sum = HoeffdingTail(out.combined_z);
  out.p_value_bound = std::min(1.0, 2 * std::min(b_best, b_sum));
  return out;
}

CorrectedPValue SidakCorrection(double p_value, double log10_p_value, int64_t n) {
  CorrectedPValue out;
  if (!(p_value >= 0) || p_value >= 1) return out;  // NaN or 1: nothing to claim
  if (n <= 1) return {p_value, log10_p_value};
  const double count = static_cast<double>(n);
  const double log10_approx = log10_p_value + std::log10(count);
  if (p_value > 0) {
    const double corrected = -std::expm1(count * std::log1p(-p_value));
    if (corrected >= std::numeric_limits<double>::min()) {
      return {std::min(corrected, 1.0), std::log10(std::min(corrected, 1.0))};
    }
  }
  // p (or n p) is below the normal doubles: 1 - (1 - p)^n = n p to within n p.
  return {std::pow(10.0, log10_approx), log10_approx};
}

}  // namespace pointmark
