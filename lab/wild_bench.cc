#include "lab/wild_bench.h"

#include <Eigen/Geometry>
#include <Eigen/SVD>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <exception>
#include <functional>
#include <map>
#include <numbers>
#include <random>
#include <utility>

#include "core/attacks/attacks.h"
#include "core/attacks/scene.h"
#include "core/io/cloud_io.h"
#include "core/watermark.h"

namespace pointmark::lab {
namespace {

constexpr char kOwnerKey[] = "wild bench owner key";

// SplitMix64's finalizer: decorrelates nearby seeds.
uint64_t Mix(uint64_t z) {
  z += 0x9E3779B97F4A7C15ull;
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

// The seed of one random stream of (class, seed): FNV-1a of the class name,
// so a class's draws depend on its name only, never on its place in the list.
enum Stream : uint64_t { kAttack = 1, kPose = 2, kDirection = 3, kAffine = 4 };
uint64_t StreamSeed(std::string_view attack_class, uint64_t seed, Stream stream) {
  uint64_t h = 1469598103934665603ull;
  for (char c : attack_class) {
    h ^= static_cast<unsigned char>(c);
    h *= 1099511628211ull;
  }
  return Mix(h ^ Mix(Mix(seed) + stream));
}

// Uniform on [0, 1) from the top 53 bits (our mapping, not the library's).
double Uniform(std::mt19937_64& rng) { return static_cast<double>(rng() >> 11) * 0x1.0p-53; }

// The uniformly random rotation ApplySimilarity draws for `seed`, read off by
// turning the unit vectors: core/attacks keeps the one Haar sampler.
Result<Eigen::Matrix3d> HaarRotation(uint64_t seed) {
  PointCloud basis;
  basis.positions = Eigen::Matrix3d::Identity();
  PM_ASSIGN_OR_RETURN(const PointCloud turned, ApplySimilarity(basis, {.seed = seed}));
  return Eigen::Matrix3d(turned.positions.transpose());  // row i of the output is (R e_i)^T
}

// A uniform unit vector: the image of +z under a Haar rotation.
Result<Eigen::Vector3d> RandomDirection(uint64_t seed) {
  PM_ASSIGN_OR_RETURN(const Eigen::Matrix3d r, HaarRotation(seed));
  return Eigen::Vector3d(r.col(2));
}

Eigen::Vector3d Centroid(const PointCloud& cloud) {
  return cloud.positions.colwise().mean().transpose();
}

// x -> linear (x - center) + center + shift: the linear part acts about the
// model's centroid, so `shift` is how far the model actually moves.
AffineTransform AboutCenter(const Eigen::Matrix3d& linear, const Eigen::Vector3d& center,
                            const Eigen::Vector3d& shift) {
  return {linear, center - linear * center + shift};
}

// A translation of about one diagonal: a uniform direction times U(0.5, 1.5)
// diagonals.
Result<Eigen::Vector3d> RandomShift(uint64_t seed, double diagonal) {
  PM_ASSIGN_OR_RETURN(const Eigen::Vector3d direction, RandomDirection(Mix(seed + 1)));
  std::mt19937_64 rng(seed);
  return Eigen::Vector3d((0.5 + Uniform(rng)) * diagonal * direction);
}

// The random similarity pose: Haar rotation, scale log-uniform in [0.5, 2]
// about the model's centroid, and a shift of about one diagonal.
Result<AffineTransform> RandomPose(const PointCloud& model, uint64_t seed) {
  std::mt19937_64 rng(seed);
  const double scale = std::exp(std::log(0.5) + Uniform(rng) * std::log(4.0));
  PM_ASSIGN_OR_RETURN(const Eigen::Matrix3d rotation, HaarRotation(Mix(seed + 2)));
  PM_ASSIGN_OR_RETURN(const Eigen::Vector3d shift,
                      RandomShift(Mix(seed + 3), ComputeBoundingBox(model.positions).Diagonal()));
  return AboutCenter(scale * rotation, Centroid(model), shift);
}

// The affine class: R D H about the centroid, D three scales uniform in
// [0.6, 1.5], H unit upper triangular with shears uniform in [-0.3, 0.3].
Result<AffineTransform> RandomStretch(const PointCloud& model, uint64_t seed) {
  std::mt19937_64 rng(seed);
  Eigen::Matrix3d scales = Eigen::Matrix3d::Zero();
  for (int a = 0; a < 3; ++a) scales(a, a) = 0.6 + 0.9 * Uniform(rng);
  Eigen::Matrix3d shear = Eigen::Matrix3d::Identity();
  for (auto [r, c] : {std::pair{0, 1}, std::pair{0, 2}, std::pair{1, 2}}) {
    shear(r, c) = 0.6 * Uniform(rng) - 0.3;
  }
  PM_ASSIGN_OR_RETURN(const Eigen::Matrix3d rotation, HaarRotation(Mix(seed + 2)));
  PM_ASSIGN_OR_RETURN(const Eigen::Vector3d shift,
                      RandomShift(Mix(seed + 3), ComputeBoundingBox(model.positions).Diagonal()));
  return AboutCenter(rotation * scales * shear, Centroid(model), shift);
}

Result<WildSuspect> Posed(Result<PointCloud> attacked, const AffineTransform& pose) {
  if (!attacked.ok()) return attacked.status();
  PM_ASSIGN_OR_RETURN(PointCloud moved, ApplyAffine(*attacked, {.linear = pose.linear,
                                                                .translation = pose.translation}));
  return WildSuspect{std::move(moved), pose};
}

struct AttackClass {
  std::string name;
  std::string description;  // for the legend
  std::function<Result<WildSuspect>(const PointCloud& marked, std::string_view name, uint64_t seed)>
      make;
};

Result<WildSuspect> CropThenPose(const PointCloud& marked, std::string_view name, uint64_t seed,
                                 double percent) {
  PM_ASSIGN_OR_RETURN(const Eigen::Vector3d direction,
                      RandomDirection(StreamSeed(name, seed, kDirection)));
  PM_ASSIGN_OR_RETURN(const AffineTransform pose,
                      RandomPose(marked, StreamSeed(name, seed, kPose)));
  return Posed(CropHalfSpace(marked, {.direction = direction, .percent = percent}), pose);
}

Result<WildSuspect> ClutterThenPose(const PointCloud& marked, std::string_view name, uint64_t seed,
                                    double ratio) {
  PM_ASSIGN_OR_RETURN(const AffineTransform pose,
                      RandomPose(marked, StreamSeed(name, seed, kPose)));
  return Posed(AddClutter(marked, {.ratio = ratio, .seed = StreamSeed(name, seed, kAttack)}), pose);
}

const std::vector<AttackClass>& Classes() {
  static const std::vector<AttackClass> classes = {
      {"crop-half+similarity",
       "CropHalfSpace cuts 50 % of the points beyond a plane through the median along a random "
       "direction; then the pose.",
       [](const PointCloud& m, std::string_view n, uint64_t s) {
         return CropThenPose(m, n, s, 50);
       }},
      {"crop-quarter+similarity",
       "CropHalfSpace cuts 75 % (25 % kept) beyond a plane along a random direction; then the "
       "pose.",
       [](const PointCloud& m, std::string_view n, uint64_t s) {
         return CropThenPose(m, n, s, 75);
       }},
      {"combined+similarity",
       "The paper's combined attack as core/attacks/combined.cc runs it: random removal of 25 %, "
       "a half-space crop of 50 % of the rest (random direction), uniform noise of intensity "
       "0.002, and its random affine step I + 0.1 K (K entries U(-1, 1), RandomAffine, about the "
       "coordinate origin), the last applied by the bench so that it is known; then the pose.",
       [](const PointCloud& m, std::string_view n, uint64_t s) -> Result<WildSuspect> {
         PM_ASSIGN_OR_RETURN(const Eigen::Vector3d direction,
                             RandomDirection(StreamSeed(n, s, kDirection)));
         PM_ASSIGN_OR_RETURN(PointCloud attacked,
                             CombinedAttack(m, {.removal_percent = 25,
                                                .crop_percent = 50,
                                                .crop_direction = direction,
                                                .noise_intensity = 0.002,
                                                .affine_magnitude = 0,
                                                .seed = StreamSeed(n, s, kAttack)}));
         PM_ASSIGN_OR_RETURN(const AffineOptions affine,
                             RandomAffine(StreamSeed(n, s, kAffine), kDefaultAffineMagnitude));
         PM_ASSIGN_OR_RETURN(const AffineTransform pose, RandomPose(m, StreamSeed(n, s, kPose)));
         const AffineTransform known =
             pose.Compose(AffineTransform{affine.linear, affine.translation});
         return Posed(std::move(attacked), known);
       }},
      {"clutter1x+similarity",
       "AddClutter with ratio 1 (as many points of unrelated primitives beside the model); then "
       "the pose, applied to the whole scene.",
       [](const PointCloud& m, std::string_view n, uint64_t s) {
         return ClutterThenPose(m, n, s, 1);
       }},
      {"clutter2x+similarity", "AddClutter with ratio 2; then the pose, of the whole scene.",
       [](const PointCloud& m, std::string_view n, uint64_t s) {
         return ClutterThenPose(m, n, s, 2);
       }},
      {"single-view+similarity",
       "ScanFromViewpoint from a random direction with its defaults (cells of 1 % of the "
       "diagonal or 2.5 spacings, depth tolerance 2.5 cells, no scanner noise); then the pose.",
       [](const PointCloud& m, std::string_view n, uint64_t s) -> Result<WildSuspect> {
         PM_ASSIGN_OR_RETURN(const AffineTransform pose, RandomPose(m, StreamSeed(n, s, kPose)));
         return Posed(ScanFromViewpoint(m, {.seed = StreamSeed(n, s, kAttack)}), pose);
       }},
      {"affine",
       "x -> R D H (x - c) + c + t about the centroid c: R a uniform rotation, D three scales "
       "uniform in [0.6, 1.5], H unit upper triangular with three shears uniform in [-0.3, 0.3], "
       "t as the pose's. Built by the bench and applied with ApplyAffine (RandomAffine's I + m K, "
       "m <= 0.25, is a near-identity map, too weak for this class).",
       [](const PointCloud& m, std::string_view n, uint64_t s) -> Result<WildSuspect> {
         PM_ASSIGN_OR_RETURN(const AffineTransform stretch,
                             RandomStretch(m, StreamSeed(n, s, kPose)));
         return Posed(m, stretch);
       }},
      {"quantized-8bit-in-place",
       "QuantizeCoordinates to 8 bits per axis; no transform (the known map is the identity).",
       [](const PointCloud& m, std::string_view, uint64_t) -> Result<WildSuspect> {
         PM_ASSIGN_OR_RETURN(PointCloud q, QuantizeCoordinates(m, {.bits = 8}));
         return WildSuspect{std::move(q), AffineTransform{}};
       }},
      {"none+similarity", "The marked copy unattacked, in the pose: the baseline.",
       [](const PointCloud& m, std::string_view n, uint64_t s) -> Result<WildSuspect> {
         PM_ASSIGN_OR_RETURN(const AffineTransform pose, RandomPose(m, StreamSeed(n, s, kPose)));
         return Posed(m, pose);
       }},
  };
  return classes;
}

std::string Fmt(const char* f, double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, f, v);
  return buf;
}

// Median of a non-empty list (mean of the middle two for an even count).
double Median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const size_t h = v.size() / 2;
  return v.size() % 2 ? v[h] : (v[h - 1] + v[h]) / 2;
}

// "median / max" of `values` printed with `f`, "-" when empty.
std::string MedianMax(const char* f, const std::vector<double>& values) {
  if (values.empty()) return "-";
  return Fmt(f, Median(values)) + " / " + Fmt(f, *std::max_element(values.begin(), values.end()));
}

// Table-safe text: no pipes, no line breaks, at most `limit` characters.
std::string Cell(std::string text, size_t limit = 160) {
  for (char& c : text) {
    if (c == '|') c = '/';
    if (c == '\n' || c == '\r') c = ' ';
  }
  if (text.size() > limit) text = text.substr(0, limit - 3) + "...";
  return text;
}

// What one suspect gave.
struct Outcome {
  Eigen::Index points = 0;
  bool verified = false;  // Verify returned a report
  bool present = false;
  double log10_p = 0;
  std::string method;
  RegistrationError error;
  double seconds = -1;               // Verify's wall time; < 0 when Verify did not run
  double registration_seconds = -1;  // its registration stage's wall time
  std::string failure;               // the attack's or Verify's error
};

// Verify, with an escaping exception turned into an error: the pipeline
// reports errors as Status, so an exception is a defect, and one defective
// suspect should show in the table rather than end a long run.
Result<VerifyReport> VerifyNoThrow(const PointCloud& original, const EmbedRecord& record,
                                   const PointCloud& suspect, const VerifyOptions& options,
                                   const Progress& progress) {
  try {
    return Verify(original, record, kOwnerKey, suspect, options, progress);
  } catch (const std::exception& e) {
    return Internal(std::string("exception from Verify: ") + e.what());
  }
}

class Bench {
 public:
  Bench(const WildBenchOptions& options, std::ostream& out, std::ostream& log)
      : options_(options), out_(out), log_(log) {}

  Status Run() {
    PM_ASSIGN_OR_RETURN(const CloudFile file, ReadCloudFile(options_.model));
    const PointCloud& model = file.cloud();
    const double diagonal = ComputeBoundingBox(model.positions).Diagonal();
    const Eigen::Vector3d centroid = Centroid(model);
    WatermarkParams params;
    params.strength = options_.strength;
    EmbedOptions eo;
    eo.threads = options_.threads;
    eo.copy_nonce = CopyNonce{};  // a fixed copy: the tables repeat run to run
    log_ << "wild: embedding " << options_.model << " (strength " << options_.strength << ") ...\n";
    PM_ASSIGN_OR_RETURN(const EmbedResult marked, Embed(model, kOwnerKey, params, eo));

    // As the escrow keeps them: the original's registration features once.
    PM_ASSIGN_OR_RETURN(const OriginalFeatures features,
                        ComputeOriginalFeatures(model.positions, GlobalRegistrationOptions()));
    VerifyOptions vo;
    vo.registration = RegistrationMode::kAuto;
    vo.threads = options_.threads;
    vo.original_features = &features;
    std::vector<std::vector<Outcome>> outcomes;
    for (const AttackClass& c : Classes()) {
      outcomes.emplace_back();
      for (int s = 1; s <= options_.seeds; ++s) {
        Outcome o;
        Result<WildSuspect> suspect = c.make(marked.marked, c.name, static_cast<uint64_t>(s));
        if (!suspect.ok()) {
          o.failure = "attack: " + suspect.status().ToString();
        } else {
          o.points = suspect->cloud.size();
          const auto start = std::chrono::steady_clock::now();
          // Registration ends where MLS resampling starts.
          std::chrono::steady_clock::time_point registered = start;
          Progress progress;
          progress.report = [&](std::string_view stage, double fraction) {
            if (stage == "mls" && fraction == 0) registered = std::chrono::steady_clock::now();
          };
          Result<VerifyReport> report =
              VerifyNoThrow(model, marked.record, suspect->cloud, vo, progress);
          o.seconds =
              std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
          o.registration_seconds = std::chrono::duration<double>(registered - start).count();
          if (!report.ok()) {
            o.failure = "verify: " + report.status().ToString();
          } else {
            o.verified = true;
            o.present = report->present;
            o.log10_p = report->log10_p_value;
            o.method = report->registration;
            o.error = MeasureRegistrationError(
                {report->registration_linear, report->registration_translation},
                suspect->original_to_suspect, centroid, diagonal);
          }
        }
        LogOutcome(c.name, s, o);
        outcomes.back().push_back(std::move(o));
      }
    }
    WriteTable(model, marked, diagonal, outcomes);
    return Status::Ok();
  }

 private:
  void LogOutcome(const std::string& name, int seed, const Outcome& o) {
    log_ << "wild: " << name << " seed " << seed << "/" << options_.seeds << ": ";
    if (!o.verified) {
      log_ << "FAILED " << o.failure << "\n";
      return;
    }
    log_ << o.points << " points, " << (o.present ? "present" : "absent") << ", log10 p "
         << Fmt("%.1f", o.log10_p) << ", " << o.method << ", rotation error "
         << Fmt("%.2f", o.error.rotation_degrees) << " deg, linear error "
         << Fmt("%.3f", o.error.linear_error) << ", translation error "
         << Fmt("%.4f", o.error.translation_error) << ", " << Fmt("%.2f", o.seconds) << " s\n";
  }

  void WriteTable(const PointCloud& model, const EmbedResult& marked, double diagonal,
                  const std::vector<std::vector<Outcome>>& outcomes) {
    const std::string& path = options_.model;
    out_ << "## Suspects in the wild: " << path.substr(path.find_last_of('/') + 1) << "\n\n";
    if (!options_.command.empty()) out_ << "```sh\n" << options_.command << "\n```\n\n";
    const WatermarkParams& p = marked.record.params;
    out_ << model.size() << " points, bounding-box diagonal " << Fmt("%.4g", diagonal)
         << ". Marked once with " << p.bits << "/" << p.chip_rate << "/" << p.freq_usage
         << " (default parameters), strength " << Fmt("%g", p.strength) << " (RMS displacement "
         << Fmt("%.4f", 100 * marked.distortion.rms_fraction) << " % of the diagonal), "
         << marked.record.patches.size() << " patches, key \"" << kOwnerKey
         << "\". Every suspect is verified with registration auto and no correspondences; present "
            "when p <= 1e-6. Seeds 1.."
         << options_.seeds << " per class; every random draw derives from (class, seed).\n\n";
    out_ << "| class | points: median (min-max) | present | log10 p: median / max | registration "
            "| rotation error (deg): median / max | scale error: median / max | linear error: "
            "median / max | translation error (of diagonal): median / max | registration (s): "
            "median / max | verify (s): median / max | failures |\n";
    out_ << "|---|---|---|---|---|---|---|---|---|---|---|---|\n";
    const std::vector<AttackClass>& classes = Classes();
    for (size_t c = 0; c < classes.size(); ++c) {
      std::vector<double> points, log10_p, rotation, scale, linear, translation, seconds,
          registration_seconds;
      std::map<std::string, int> methods;
      int present = 0, failures = 0;
      std::string first_failure;
      for (const Outcome& o : outcomes[c]) {
        if (o.points > 0) points.push_back(static_cast<double>(o.points));
        if (o.seconds >= 0) seconds.push_back(o.seconds);
        if (o.registration_seconds > 0) registration_seconds.push_back(o.registration_seconds);
        if (!o.verified) {
          ++failures;
          if (first_failure.empty()) first_failure = o.failure;
          continue;
        }
        present += o.present;
        log10_p.push_back(o.log10_p);
        ++methods[o.method];
        rotation.push_back(o.error.rotation_degrees);
        scale.push_back(o.error.scale_error);
        linear.push_back(o.error.linear_error);
        translation.push_back(o.error.translation_error);
      }
      // Most frequent first; ties by name.
      std::vector<std::pair<std::string, int>> by_count(methods.begin(), methods.end());
      std::stable_sort(by_count.begin(), by_count.end(),
                       [](const auto& a, const auto& b) { return a.second > b.second; });
      std::string method_text;
      for (const auto& [name, count] : by_count) {
        method_text += (method_text.empty() ? "" : ", ") + name + " " + std::to_string(count);
      }
      if (failures > 0) {
        method_text +=
            (method_text.empty() ? "" : ", ") + std::string("error ") + std::to_string(failures);
      }
      std::string point_text = "-";
      if (!points.empty()) {
        const auto [lo, hi] = std::minmax_element(points.begin(), points.end());
        point_text =
            Fmt("%.0f", Median(points)) + " (" + Fmt("%.0f", *lo) + "-" + Fmt("%.0f", *hi) + ")";
      }
      // The affine class has no rotation or scale to recover: see linear error.
      const bool affine = classes[c].name == "affine";
      out_ << "| " << classes[c].name << " | " << point_text << " | " << present << "/"
           << outcomes[c].size() << " | " << MedianMax("%.1f", log10_p) << " | "
           << (method_text.empty() ? "-" : method_text) << " | "
           << (affine ? "-" : MedianMax("%.2f", rotation)) << " | "
           << (affine ? "-" : MedianMax("%.4f", scale)) << " | " << MedianMax("%.4f", linear)
           << " | " << MedianMax("%.4f", translation) << " | "
           << MedianMax("%.2f", registration_seconds) << " | " << MedianMax("%.2f", seconds)
           << " | "
           << (failures == 0 ? std::string("-")
                             : std::to_string(failures) + ", first: " + Cell(first_failure))
           << " |\n";
    }
    out_ << "\n";
    out_ << "The pose: a uniformly random rotation and a uniform scale log-uniform in [0.5, 2], "
            "both about the model's centroid, then a translation of a uniform direction times "
            "U(0.5, 1.5) diagonals. Classes (each made from the marked cloud):\n\n";
    for (const AttackClass& c : classes) out_ << "- `" << c.name << "`: " << c.description << "\n";
    out_ << "\nColumns. Present: decided present / seeds (a failure counts as not present). "
            "log10 p: the corrected p-value's log10 over the suspects Verify reported on; max is "
            "the worst. Registration: Verify's method per suspect. The errors compare "
            "Verify's suspect-to-original map with the known original-to-suspect map: their "
            "composition C should be the identity, M its linear part. Rotation error: the angle "
            "of the rotation nearest M (180 for a mirror image); scale error: |cbrt(|det M|) - 1|; "
            "linear error: the largest singular value of M - I (for the affine class the only "
            "linear measure); translation error: |C(c) - c| / diagonal at the original's "
            "centroid c. Verify: wall time per suspect (registration, resampling and "
            "detection), every call that ran.\n\n";
  }

  const WildBenchOptions& options_;
  std::ostream& out_;
  std::ostream& log_;
};

}  // namespace

const std::vector<std::string>& WildAttackClasses() {
  static const std::vector<std::string> names = [] {
    std::vector<std::string> v;
    for (const AttackClass& c : Classes()) v.push_back(c.name);
    return v;
  }();
  return names;
}

Result<WildSuspect> MakeWildSuspect(const PointCloud& marked, std::string_view attack_class,
                                    uint64_t seed) {
  std::string known;
  for (const AttackClass& c : Classes()) {
    if (c.name == attack_class) return c.make(marked, c.name, seed);
    known += (known.empty() ? "" : ", ") + c.name;
  }
  return InvalidArgument("unknown attack class \"" + std::string(attack_class) +
                         "\" (known: " + known + ")");
}

RegistrationError MeasureRegistrationError(const AffineTransform& suspect_to_original,
                                           const AffineTransform& original_to_suspect,
                                           const Eigen::Vector3d& at, double diagonal) {
  const AffineTransform composed = suspect_to_original.Compose(original_to_suspect);
  const Eigen::Matrix3d& m = composed.linear;
  RegistrationError e;
  const double det = m.determinant();
  if (det < 0) {
    e.rotation_degrees = 180;
  } else {
    const Eigen::JacobiSVD<Eigen::Matrix3d> svd(m, Eigen::ComputeFullU | Eigen::ComputeFullV);
    const Eigen::Matrix3d rotation = svd.matrixU() * svd.matrixV().transpose();
    const double cosine = std::clamp((rotation.trace() - 1) / 2, -1.0, 1.0);
    e.rotation_degrees = std::acos(cosine) * 180 / std::numbers::pi;
  }
  e.scale_error = std::abs(std::cbrt(std::abs(det)) - 1);
  e.linear_error = Eigen::JacobiSVD<Eigen::Matrix3d>(m - Eigen::Matrix3d::Identity())
                       .singularValues()
                       .maxCoeff();
  e.translation_error = (composed.Apply(at) - at).norm() / diagonal;
  return e;
}

Status RunWildBench(const WildBenchOptions& options, std::ostream& out, std::ostream& log) {
  if (options.seeds < 1) {
    return InvalidArgument("seeds must be >= 1, got " + std::to_string(options.seeds));
  }
  if (!(options.strength > 0 && options.strength <= 0.1)) {
    return InvalidArgument("strength must be in (0, 0.1], got " + FormatNumber(options.strength));
  }
  return Bench(options, out, log).Run();
}

}  // namespace pointmark::lab
