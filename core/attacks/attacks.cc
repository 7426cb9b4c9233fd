// The attack registry: every attack by name, with string parameters.
#include "core/attacks/attacks.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <functional>
#include <string>
#include <string_view>
#include <vector>

#include "core/attacks/attack_internal.h"
#include "core/attacks/scene.h"

namespace pointmark {

namespace {

std::string FormatVector(const Eigen::Vector3d& v) {
  return FormatNumber(v.x()) + "," + FormatNumber(v.y()) + "," + FormatNumber(v.z());
}

// Reads the parameters of one spec; a setter leaves its output untouched when
// the parameter is absent, so Options defaults stay the single source.
class Params {
 public:
  explicit Params(const std::map<std::string, std::string>& values) : values_(values) {}

  bool Has(const std::string& name) const { return values_.count(name) > 0; }

  // The raw value, or `fallback` when absent.
  std::string Text(const std::string& name, const std::string& fallback) const {
    return Has(name) ? values_.at(name) : fallback;
  }

  Status Number(const std::string& name, double* out) const {
    if (!Has(name)) return Status::Ok();
    return ParseNumber(name, values_.at(name), out);
  }

  Status Integer(const std::string& name, int* out) const {
    if (!Has(name)) return Status::Ok();
    const std::string& text = values_.at(name);
    int value = 0;
    const auto [end, error] = std::from_chars(text.data(), text.data() + text.size(), value);
    if (error != std::errc() || end != text.data() + text.size()) {
      return InvalidArgument("parameter \"" + name + "\": cannot parse \"" + text +
                             "\" as an integer");
    }
    *out = value;
    return Status::Ok();
  }

  // `count` comma-separated numbers.
  Status Numbers(const std::string& name, int count, double* out) const {
    if (!Has(name)) return Status::Ok();
    const std::string& text = values_.at(name);
    std::vector<double> parsed;
    size_t start = 0;
    while (true) {
      const size_t comma = text.find(',', start);
      const std::string item =
          text.substr(start, comma == std::string::npos ? std::string::npos : comma - start);
      double value = 0;
      PM_RETURN_IF_ERROR(ParseNumber(name, item, &value));
      parsed.push_back(value);
      if (comma == std::string::npos) break;
      start = comma + 1;
    }
    if (static_cast<int>(parsed.size()) != count) {
      return InvalidArgument("parameter \"" + name + "\": needs " + std::to_string(count) +
                             " comma-separated numbers, got " + std::to_string(parsed.size()) +
                             " in \"" + text + "\"");
    }
    std::copy(parsed.begin(), parsed.end(), out);
    return Status::Ok();
  }

  Status Vector(const std::string& name, Eigen::Vector3d* out) const {
    return Numbers(name, 3, out->data());
  }

  // "x", "-y", ..., "random" (drawn from `seed`) or three numbers.
  Status Direction(const std::string& name, uint64_t seed, Eigen::Vector3d* out) const {
    if (!Has(name)) return Status::Ok();
    const std::string& text = values_.at(name);
    if (text == "random") {
      *out = attack_internal::Random(seed).UnitVector();
      return Status::Ok();
    }
    const bool negative = !text.empty() && text[0] == '-';
    const std::string_view axis = std::string_view(text).substr(negative ? 1 : 0);
    if (axis == "x" || axis == "y" || axis == "z") {
      *out = Eigen::Vector3d::Unit(axis[0] - 'x') * (negative ? -1.0 : 1.0);
      return Status::Ok();
    }
    return Vector(name, out);
  }

 private:
  static Status ParseNumber(const std::string& name, const std::string& text, double* out) {
    double value = 0;
    const auto [end, error] = std::from_chars(text.data(), text.data() + text.size(), value);
    if (error != std::errc() || end != text.data() + text.size() || !std::isfinite(value)) {
      return InvalidArgument("parameter \"" + name + "\": cannot parse \"" + text +
                             "\" as a finite number");
    }
    *out = value;
    return Status::Ok();
  }

  const std::map<std::string, std::string>& values_;
};

using Runner = std::function<Result<PointCloud>(const PointCloud&, const Params&, uint64_t seed,
                                                const Progress&)>;

struct Entry {
  AttackInfo info;
  Runner run;
};

// Seed streams for registry-level draws, apart from the attacks' own.
constexpr uint64_t kDirectionStream = 1000;

std::vector<Entry> MakeRegistry() {
  std::vector<Entry> entries;

  const NoiseOptions noise;
  entries.push_back(
      {{"noise",
        "additive uniform noise on every coordinate",
        {{"intensity", FormatNumber(noise.intensity),
          "max displacement per coordinate as a fraction of the largest bbox extent, [0, 1]"}}},
       [](const PointCloud& cloud, const Params& p, uint64_t seed,
          const Progress&) -> Result<PointCloud> {
         NoiseOptions o{.seed = seed};
         PM_RETURN_IF_ERROR(p.Number("intensity", &o.intensity));
         return AddUniformNoise(cloud, o);
       }});

  const RemovalOptions removal;
  entries.push_back(
      {{"remove",
        "random point removal (simplification); survivors keep their order",
        {{"percent", FormatNumber(removal.percent), "share of points removed, [0, 100)"}}},
       [](const PointCloud& cloud, const Params& p, uint64_t seed,
          const Progress&) -> Result<PointCloud> {
         RemovalOptions o{.seed = seed};
         PM_RETURN_IF_ERROR(p.Number("percent", &o.percent));
         return RemoveRandomPoints(cloud, o);
       }});

  const ResampleOptions resample;
  entries.push_back(
      {{"resample",
        "new sample of the MLS surface, no point at an original position",
        {{"fraction", FormatNumber(resample.fraction),
          "share of the surface resampled, (0, 1]; below 1 a ball around a random point"},
         {"min_offset", FormatNumber(resample.min_offset),
          "smallest tangential offset, in local spacings, (0, max_offset]"},
         {"max_offset", FormatNumber(resample.max_offset),
          "largest tangential offset, in local spacings, [min_offset, 2]"},
         {"neighbors", std::to_string(resample.neighbors),
          "neighbours for tangent plane and spacing, [3, 64]"}}},
       [](const PointCloud& cloud, const Params& p, uint64_t seed,
          const Progress& progress) -> Result<PointCloud> {
         ResampleOptions o;
         o.seed = seed;
         PM_RETURN_IF_ERROR(p.Number("fraction", &o.fraction));
         PM_RETURN_IF_ERROR(p.Number("min_offset", &o.min_offset));
         PM_RETURN_IF_ERROR(p.Number("max_offset", &o.max_offset));
         PM_RETURN_IF_ERROR(p.Integer("neighbors", &o.neighbors));
         return ResampleSurface(cloud, o, progress);
       }});

  const HalfSpaceCropOptions plane;
  entries.push_back(
      {{"crop_plane",
        "cut away the points beyond a plane",
        {{"direction", "x",
          "plane normal, points far along it are cut: x, -x, y, -y, z, -z, random or \"a,b,c\""},
         {"percent", FormatNumber(plane.percent), "share of points cut away, [0, 100)"}}},
       [](const PointCloud& cloud, const Params& p, uint64_t seed,
          const Progress&) -> Result<PointCloud> {
         HalfSpaceCropOptions o;
         PM_RETURN_IF_ERROR(p.Direction(
             "direction", attack_internal::DeriveSeed(seed, kDirectionStream), &o.direction));
         PM_RETURN_IF_ERROR(p.Number("percent", &o.percent));
         return CropHalfSpace(cloud, o);
       }});

  const BoxCropOptions box;
  entries.push_back(
      {{"crop_box",
        "keep the points inside an axis-aligned box given in bbox fractions",
        {{"min_fraction", FormatVector(box.min_fraction), "box corner \"x,y,z\", each in [0, 1)"},
         {"max_fraction", FormatVector(box.max_fraction),
          "box corner \"x,y,z\", each in (min_fraction, 1]"}}},
       [](const PointCloud& cloud, const Params& p, uint64_t,
          const Progress&) -> Result<PointCloud> {
         BoxCropOptions o;
         PM_RETURN_IF_ERROR(p.Vector("min_fraction", &o.min_fraction));
         PM_RETURN_IF_ERROR(p.Vector("max_fraction", &o.max_fraction));
         return CropBox(cloud, o);
       }});

  const SimilarityOptions similarity;
  entries.push_back(
      {{"similarity",
        "rotation, uniform scale and translation: p' = scale * R * p + translation",
        {{"angle", "random",
          "rotation angle in degrees about `axis`, or random (a uniform random rotation)"},
         {"axis", FormatVector(similarity.axis), "rotation axis \"a,b,c\" or x, y, z"},
         {"scale", FormatNumber(similarity.scale), "uniform scale factor, > 0"},
         {"translation", FormatVector(similarity.translation),
          "\"x,y,z\" in the cloud's coordinate units"}}},
       [](const PointCloud& cloud, const Params& p, uint64_t seed,
          const Progress&) -> Result<PointCloud> {
         SimilarityOptions o{.seed = seed};
         const std::string angle = p.Text("angle", "random");
         o.random_rotation = angle == "random";
         if (!o.random_rotation) PM_RETURN_IF_ERROR(p.Number("angle", &o.angle_degrees));
         PM_RETURN_IF_ERROR(
             p.Direction("axis", attack_internal::DeriveSeed(seed, kDirectionStream), &o.axis));
         PM_RETURN_IF_ERROR(p.Number("scale", &o.scale));
         PM_RETURN_IF_ERROR(p.Vector("translation", &o.translation));
         return ApplySimilarity(cloud, o);
       }});

  entries.push_back({{"affine",
                      "affine map p' = A * p + translation, A given or random near the identity",
                      {{"matrix", "random", "A as 9 comma-separated numbers, row-major, or random"},
                       {"magnitude", FormatNumber(kDefaultAffineMagnitude),
                        "for a random A: each entry of A - I within +-magnitude, [0, 0.25]"},
                       {"translation", "0,0,0", "\"x,y,z\" in the cloud's coordinate units"}}},
                     [](const PointCloud& cloud, const Params& p, uint64_t seed,
                        const Progress&) -> Result<PointCloud> {
                       AffineOptions o;
                       if (p.Text("matrix", "random") == "random") {
                         double magnitude = kDefaultAffineMagnitude;
                         PM_RETURN_IF_ERROR(p.Number("magnitude", &magnitude));
                         PM_ASSIGN_OR_RETURN(o, RandomAffine(seed, magnitude));
                       } else {
                         if (p.Has("magnitude")) {
                           return InvalidArgument(
                               "parameter \"magnitude\" applies only to matrix=random");
                         }
                         // Row-major text into Eigen's column-major storage.
                         Eigen::Matrix<double, 3, 3, Eigen::RowMajor> a;
                         PM_RETURN_IF_ERROR(p.Numbers("matrix", 9, a.data()));
                         o.linear = a;
                       }
                       PM_RETURN_IF_ERROR(p.Vector("translation", &o.translation));
                       return ApplyAffine(cloud, o);
                     }});

  const LaplacianSmoothingOptions laplacian;
  entries.push_back(
      {{"laplacian",
        "Laplacian smoothing over the symmetric kNN graph (uniform weights)",
        {{"iterations", std::to_string(laplacian.iterations), "number of steps, [0, 10000]"},
         {"lambda", FormatNumber(laplacian.lambda), "step factor, (0, 1]"},
         {"neighbors", std::to_string(laplacian.neighbors), "k of the kNN graph, [1, 64]"}}},
       [](const PointCloud& cloud, const Params& p, uint64_t,
          const Progress& progress) -> Result<PointCloud> {
         LaplacianSmoothingOptions o;
         PM_RETURN_IF_ERROR(p.Integer("iterations", &o.iterations));
         PM_RETURN_IF_ERROR(p.Number("lambda", &o.lambda));
         PM_RETURN_IF_ERROR(p.Integer("neighbors", &o.neighbors));
         return SmoothLaplacian(cloud, o, progress);
       }});

  const TaubinSmoothingOptions taubin;
  entries.push_back(
      {{"taubin",
        "Taubin lambda|mu smoothing (low-pass without shrinkage) over the kNN graph",
        {{"iterations", std::to_string(taubin.iterations),
          "number of lambda+mu step pairs, [0, 10000]"},
         {"lambda", FormatNumber(taubin.lambda), "shrinking factor, (0, 1]"},
         {"mu", FormatNumber(taubin.mu), "unshrinking factor, [-1, -lambda)"},
         {"neighbors", std::to_string(taubin.neighbors), "k of the kNN graph, [1, 64]"}}},
       [](const PointCloud& cloud, const Params& p, uint64_t,
          const Progress& progress) -> Result<PointCloud> {
         TaubinSmoothingOptions o;
         PM_RETURN_IF_ERROR(p.Integer("iterations", &o.iterations));
         PM_RETURN_IF_ERROR(p.Number("lambda", &o.lambda));
         PM_RETURN_IF_ERROR(p.Number("mu", &o.mu));
         PM_RETURN_IF_ERROR(p.Integer("neighbors", &o.neighbors));
         return SmoothTaubin(cloud, o, progress);
       }});

  const QuantizationOptions quantization;
  entries.push_back({{"quantize",
                      "snap coordinates to a regular grid over the bounding box",
                      {{"bits", std::to_string(quantization.bits), "bits per axis, [1, 32]"}}},
                     [](const PointCloud& cloud, const Params& p, uint64_t,
                        const Progress&) -> Result<PointCloud> {
                       QuantizationOptions o;
                       PM_RETURN_IF_ERROR(p.Integer("bits", &o.bits));
                       return QuantizeCoordinates(cloud, o);
                     }});

  entries.push_back({{"reorder", "random permutation of the points (colors follow)", {}},
                     [](const PointCloud& cloud, const Params&, uint64_t seed, const Progress&)
                         -> Result<PointCloud> { return ShufflePoints(cloud, {.seed = seed}); }});

  const CombinedAttackOptions combined;
  entries.push_back(
      {{"combined",
        "the paper's combined attack: random removal, half-space crop, noise, random affine",
        {{"removal_percent", FormatNumber(combined.removal_percent),
          "1. share of points removed at random, [0, 100)"},
         {"crop_percent", FormatNumber(combined.crop_percent),
          "2. share of the rest cut by a plane, [0, 100)"},
         {"crop_direction", "x", "normal of that plane: x, -x, ..., random or \"a,b,c\""},
         {"noise_intensity", FormatNumber(combined.noise_intensity),
          "3. uniform noise intensity (as noise), [0, 1]"},
         {"affine_magnitude", FormatNumber(combined.affine_magnitude),
          "4. random affine magnitude (as affine), [0, 0.25]"}}},
       [](const PointCloud& cloud, const Params& p, uint64_t seed,
          const Progress&) -> Result<PointCloud> {
         CombinedAttackOptions o{.seed = seed};
         PM_RETURN_IF_ERROR(p.Number("removal_percent", &o.removal_percent));
         PM_RETURN_IF_ERROR(p.Number("crop_percent", &o.crop_percent));
         PM_RETURN_IF_ERROR(p.Direction("crop_direction",
                                        attack_internal::DeriveSeed(seed, kDirectionStream),
                                        &o.crop_direction));
         PM_RETURN_IF_ERROR(p.Number("noise_intensity", &o.noise_intensity));
         PM_RETURN_IF_ERROR(p.Number("affine_magnitude", &o.affine_magnitude));
         return CombinedAttack(cloud, o);
       }});

  const ClutterOptions clutter;
  entries.push_back(
      {{"clutter",
        "append unrelated geometry (tori, boxes, cylinders, a wavy sheet) beside the model",
        {{"ratio", FormatNumber(clutter.ratio),
          "clutter points per model point, [0, 4]; the model's rows stay first"}}},
       [](const PointCloud& cloud, const Params& p, uint64_t seed,
          const Progress&) -> Result<PointCloud> {
         ClutterOptions o{.seed = seed};
         PM_RETURN_IF_ERROR(p.Number("ratio", &o.ratio));
         return AddClutter(cloud, o);
       }});

  const SingleViewOptions view;
  entries.push_back(
      {{"single_view",
        "orthographic rescan from one viewpoint: keep the points a depth buffer sees",
        {{"direction", "random", "towards the camera: random, x, -x, ..., or \"a,b,c\""},
         {"cell_fraction", FormatNumber(view.cell_fraction),
          "depth-buffer cell as a fraction of the bbox diagonal, [0.001, 0.1] (at least 2.5 "
          "point spacings)"},
         {"depth_tolerance", FormatNumber(view.depth_tolerance),
          "depth kept behind the front of each cell, in cells, [0, 10]"},
         {"noise_sigma", FormatNumber(view.noise_sigma),
          "depth noise sigma as a fraction of the bbox diagonal, [0, 0.05]"}}},
       [](const PointCloud& cloud, const Params& p, uint64_t seed,
          const Progress&) -> Result<PointCloud> {
         SingleViewOptions o{.seed = seed};
         if (p.Text("direction", "random") != "random") {
           o.random_direction = false;
           PM_RETURN_IF_ERROR(p.Direction("direction", seed, &o.direction));
         }
         PM_RETURN_IF_ERROR(p.Number("cell_fraction", &o.cell_fraction));
         PM_RETURN_IF_ERROR(p.Number("depth_tolerance", &o.depth_tolerance));
         PM_RETURN_IF_ERROR(p.Number("noise_sigma", &o.noise_sigma));
         return ScanFromViewpoint(cloud, o);
       }});

  return entries;
}

const std::vector<Entry>& Registry() {
  static const std::vector<Entry> registry = MakeRegistry();
  return registry;
}

}  // namespace

std::vector<AttackInfo> ListAttacks() {
  std::vector<AttackInfo> infos;
  for (const Entry& entry : Registry()) infos.push_back(entry.info);
  return infos;
}

Result<PointCloud> RunAttack(const PointCloud& cloud, const AttackSpec& spec,
                             const Progress& progress) {
  const Entry* entry = nullptr;
  std::string known;
  for (const Entry& e : Registry()) {
    if (e.info.name == spec.name) entry = &e;
    known += (known.empty() ? "" : ", ") + e.info.name;
  }
  if (entry == nullptr) {
    return InvalidArgument("unknown attack \"" + spec.name + "\" (known: " + known + ")");
  }
  const std::string context = "attack \"" + spec.name + "\"";
  for (const auto& [name, value] : spec.params) {
    bool declared = false;
    std::string names;
    for (const AttackParam& param : entry->info.params) {
      declared = declared || param.name == name;
      names += (names.empty() ? "" : ", ") + param.name;
    }
    if (!declared) {
      return InvalidArgument("unknown parameter \"" + name + "\" (parameters: " +
                             (names.empty() ? std::string("none") : names) + ")")
          .WithContext(context);
    }
  }
  Result<PointCloud> result = entry->run(cloud, Params(spec.params), spec.seed, progress);
  if (!result.ok()) return result.status().WithContext(context);
  return result;
}

}  // namespace pointmark
