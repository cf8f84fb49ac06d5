#include "stealthcov/recon/session.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <fstream>
#include <numbers>
#include <optional>
#include <stdexcept>

#include <open3d/geometry/Image.h>
#include <open3d/io/ImageIO.h>

#include "stealthcov/statistics.hpp"

namespace stealthcov::recon {
namespace {

using Clock = std::chrono::steady_clock;

double ms_since(Clock::time_point start) {
  return std::chrono::duration<double, std::milli>(Clock::now() - start).count();
}

// Periods passed by time t; the tolerance absorbs the rounding of t = k·dt.
long periods_at(double t, double period) { return static_cast<long>(std::floor(t / period + 1e-9)); }

Scene load_scene(const std::filesystem::path& path, SceneMaterials materials) {
  const std::string extension = path.extension().string();
  if (extension == ".yaml" || extension == ".yml") {
    SceneConfig config = load_scene_config(path);
    if (materials == SceneMaterials::flat_furniture) config = with_flat_furniture(std::move(config));
    return Scene::from_config(config);
  }
  if (materials == SceneMaterials::flat_furniture) {
    throw std::invalid_argument(path.string() + ": flat furniture materials need a scene YAML of boxes");
  }
  return Scene::from_mesh_file(path);
}

CameraIntrinsics intrinsics_of(const ReconstructionConfig& config) {
  return CameraIntrinsics::from_horizontal_fov(config.width, config.height,
                                               config.hfov_deg * std::numbers::pi / 180.0);
}

// Visibility for observable_samples: each viewpoint's segments cast as one batch of rays.
VisibilityOracle ray_cast_visibility(const RayTracer& tracer) {
  return [&tracer, origins = std::vector<Eigen::Vector3f>(), directions = std::vector<Eigen::Vector3f>(),
          hits = std::vector<RayHit>()](const Eigen::Vector3d& from, std::span<const Eigen::Vector3d> targets,
                                        std::span<char> visible) mutable {
    origins.assign(targets.size(), from.cast<float>());
    directions.resize(targets.size());
    for (std::size_t k = 0; k < targets.size(); ++k) directions[k] = (targets[k] - from).cast<float>();
    hits.resize(targets.size());
    // Directions end at the targets, so any hit with t < 1 blocks the view.
    tracer.intersect(origins, directions, hits, 0.0f, 1.0f);
    for (std::size_t k = 0; k < targets.size(); ++k) visible[k] = !hits[k].hit();
  };
}

SurfaceSamples on_scored_objects(const SurfaceSamples& samples, const Scene& scene) {
  std::vector<char> scored(samples.size());
  for (std::size_t i = 0; i < samples.size(); ++i) scored[i] = scene.scored(samples.object[i]);
  return samples.subset(scored);
}

// Cameras above three corners of P, a little outside it, looking at the centre of Q.
std::vector<CameraPose> picture_poses(const core::SafetyParams& flight, const core::GridSpec& region) {
  const Eigen::Vector3d target = 0.5 * (region.lo + region.hi);
  const Eigen::Vector3d lo = flight.flight_lo, hi = flight.flight_hi;
  const double z = hi.z() + 0.4;
  std::vector<CameraPose> poses;
  for (const Eigen::Vector2d& corner :
       {Eigen::Vector2d(lo.x(), lo.y()), Eigen::Vector2d(hi.x(), lo.y()), Eigen::Vector2d(hi.x(), hi.y())}) {
    const Eigen::Vector3d position(corner.x(), corner.y(), z);
    const Eigen::Vector3d to_target = target - position;
    const double yaw = std::atan2(to_target.y(), to_target.x());
    const double pitch = std::atan2(-to_target.z(), to_target.head<2>().norm());
    poses.push_back(CameraPose::from_drone_state(position, yaw, pitch));
  }
  return poses;
}

void write_png(const std::filesystem::path& path, const RgbdFrame& frame) {
  open3d::geometry::Image image;
  image.Prepare(frame.intrinsics.width, frame.intrinsics.height, 3, 1);
  std::memcpy(image.data_.data(), frame.rgb.data(), frame.rgb.size());
  if (!open3d::io::WriteImage(path.string(), image)) {
    throw std::runtime_error(path.string() + ": cannot write the image");
  }
}

// The three pictures of one tracer's scene; no tracer gives black pictures.
void write_pictures(const std::filesystem::path& out_dir, const std::string& stem, const RayTracer* tracer,
                    const std::vector<CameraPose>& poses) {
  const CameraIntrinsics intrinsics =
      CameraIntrinsics::from_horizontal_fov(640, 480, 87.0 * std::numbers::pi / 180.0);
  RgbdFrame black{.intrinsics = intrinsics,
                  .rgb = std::vector<std::uint8_t>(std::size_t(3) * intrinsics.width * intrinsics.height, 0)};
  std::optional<Renderer> renderer;
  if (tracer) renderer.emplace(*tracer, intrinsics);
  for (std::size_t k = 0; k < poses.size(); ++k) {
    const std::filesystem::path path = out_dir / (stem + "_view" + std::to_string(k) + ".png");
    write_png(path, renderer ? renderer->render(poses[k]).frame : black);
  }
}

// The pictures of a mesh in its vertex colours; a mesh without triangles gives black pictures.
void write_mesh_pictures(const std::filesystem::path& out_dir, const std::string& stem, const LabelledMesh& mesh,
                         const std::vector<CameraPose>& poses) {
  if (mesh.triangles.empty()) {
    write_pictures(out_dir, stem, nullptr, poses);
    return;
  }
  const Scene scene = Scene::from_mesh(mesh);
  const RayTracer tracer(scene);
  write_pictures(out_dir, stem, &tracer, poses);
}

// Red in the error pictures: the distance at which a model point stops counting as precise and a
// ground-truth point as recalled in F@5cm.
constexpr double kErrorFullScale = 0.05;

// Empty for a non-finite value: a metric that is undefined (a mean over no samples, a distance to
// an empty model) is left blank rather than written as nan or inf.
std::string csv_number(double value) { return std::isfinite(value) ? std::to_string(value) : ""; }

}  // namespace

// The stereo settings with the values they share with the rest of the configuration.
StereoConfig stereo_config(const ReconstructionConfig& config) {
  StereoConfig stereo = config.stereo;
  stereo.image.seed = config.noise_seed;
  stereo.depth_range.max_depth = config.fusion.depth_max;
  stereo.matching.noise_sigma = stereo.image.noise_sigma;
  return stereo;
}

// The fusion settings of the mode. A depth sensor's samples are not far behind the surfaces, so
// the occlusion rule applies to stereo depth only: with depth (600 s room, seed 1) it dropped 0.1%
// of the samples, true ones, and lowered F@2cm with the oracle operator from 0.991 to 0.982. So
// does the mesh's least weight: with depth a voxel few frames updated is a surface seen rarely, not
// one seen wrongly.
FusionConfig fusion_config(const ReconstructionConfig& config) {
  FusionConfig fusion = config.fusion;
  const bool stereo = config.mode == ReconstructionMode::rgb_stereo;
  fusion.reject_occluded = fusion.reject_occluded && stereo;
  if (!stereo) fusion.mesh_min_weight = FusionConfig{}.mesh_min_weight;
  return fusion;
}

nlohmann::json metrics_summary(const ReconMetrics& m) {
  // nlohmann writes NaN and infinity (undefined accuracy or completeness) as null.
  const nlohmann::json metrics_json = to_json(m);
  return {{"f_score_5cm", m.at_5cm.fscore},
          {"f_score_2cm", m.at_2cm.fscore},
          {"precision_5cm", m.at_5cm.precision},
          {"recall_5cm", m.at_5cm.recall},
          {"precision_2cm", m.at_2cm.precision},
          {"recall_2cm", m.at_2cm.recall},
          {"accuracy_m", m.accuracy},
          {"completeness_m", m.completeness},
          {"chamfer_m", m.chamfer},
          {"model_area_m2", m.floaters.model_area_m2},
          {"floater_area_m2", m.floaters.floater_area_m2},
          {"floater_fraction", m.floaters.floater_fraction},
          {"per_object", metrics_json["objects"]},
          {"per_region", metrics_json["regions"]}};
}

ReconstructionSession::ReconstructionSession(const ReconstructionConfig& config,
                                             const core::SafetyParams& flight,
                                             const core::GridSpec& region)
    : config_(config),
      metrics_config_{.points_per_m2 = config.sample_density},
      scene_(load_scene(config.scene, config.materials)),
      tracer_(scene_),
      renderer_(tracer_, intrinsics_of(config)),
      noise_(DepthNoiseParams{.mode = config.noise, .seed = config.noise_seed}),
      fusion_(fusion_config(config)),
      image_formation_(stereo_config(config).image),
      stereo_(stereo_config(config)),
      depth_prior_(stereo_config(config).depth_range, &fusion_) {
  if (!(config.capture_period > 0) || !(config.metrics_period > 0) || !(config.sample_density > 0) ||
      !(config.observable_spacing > 0)) {
    throw std::invalid_argument("ReconstructionSession: periods, spacing and density must be positive");
  }
  metrics_config_.regions = scene_.regions();
  const CameraIntrinsics intrinsics = intrinsics_of(config);
  const double half_vfov_deg = std::atan(0.5 * intrinsics.height / intrinsics.fy) * 180.0 / std::numbers::pi;
  const double pitch_min_deg = flight.pitch_min * 180.0 / std::numbers::pi;
  const double pitch_max_deg = flight.pitch_max * 180.0 / std::numbers::pi;
  const ObservabilityConfig observability{.max_range = config.observable_max_range,
                                          .min_elevation_deg = -(pitch_max_deg + half_vfov_deg),
                                          .max_elevation_deg = half_vfov_deg - pitch_min_deg};
  const SurfaceSamples samples = sample_surface(scene_.mesh(), config.sample_density, metrics_config_.seed);
  const SurfaceSamples observable = observable_samples(
      samples,
      lattice_viewpoints(Eigen::AlignedBox3d(flight.flight_lo, flight.flight_hi), config.observable_spacing),
      ray_cast_visibility(tracer_), observability);
  observable_surface_ = recon::observable_surface(scene_.mesh(), samples, observable);
  observable_gt_ = on_scored_objects(observable, scene_);
  picture_poses_ = picture_poses(flight, region);
}

bool ReconstructionSession::maybe_capture(double t, const core::Swarm& swarm) {
  last_time_ = t;
  const long periods = periods_at(t, config_.capture_period);
  if (periods <= captures_) return false;
  captures_ = periods;
  views_.clear();
  if (stereo()) {
    capture_stereo(t, swarm);
  } else {
    capture_depth(swarm);
  }
  if (image_observer_) image_observer_(t, views_);
  return true;
}

void ReconstructionSession::keep_view(Index drone, const RgbdFrame& view) {
  if (!image_observer_) return;
  views_.push_back({.drone = static_cast<int>(drone), .intrinsics = view.intrinsics, .rgb = view.rgb});
}

void ReconstructionSession::capture_depth(const core::Swarm& swarm) {
  for (Index i = 0; i < swarm.size(); ++i) {
    const auto render_start = Clock::now();
    const RenderOutput& view =
        renderer_.render(CameraPose::from_drone_state(swarm.position(i), swarm.yaw(i), swarm.pitch(i)));
    render_ms_.push_back(ms_since(render_start));
    keep_view(i, view.frame);
    const RgbdFrame* frame = &view.frame;
    if (config_.noise != DepthNoiseMode::none) {
      const auto noise_start = Clock::now();
      noisy_frame_.intrinsics = view.frame.intrinsics;
      noisy_frame_.pose = view.frame.pose;
      noisy_frame_.rgb = view.frame.rgb;
      noisy_frame_.depth.resize(view.frame.depth.size());
      noise_.apply(view.frame.intrinsics, view.frame.depth, view.cos_incidence, noisy_frame_.depth);
      noise_ms_.push_back(ms_since(noise_start));
      frame = &noisy_frame_;
    }
    const auto integrate_start = Clock::now();
    fusion_.integrate(*frame);
    integrate_ms_.push_back(ms_since(integrate_start));
  }
}

// Only the rendered RGB leaves the renderer here: the stereo pipeline measures depth from images.
void ReconstructionSession::capture_stereo(double t, const core::Swarm& swarm) {
  std::vector<CameraImage> images;
  for (Index i = 0; i < swarm.size(); ++i) {
    const auto render_start = Clock::now();
    const CameraPose pose = CameraPose::from_drone_state(swarm.position(i), swarm.yaw(i), swarm.pitch(i));
    const RenderOutput& view = renderer_.render(pose);
    render_ms_.push_back(ms_since(render_start));
    keep_view(i, view.frame);
    const auto image_start = Clock::now();
    images.push_back(image_formation_.form(view.frame.intrinsics, pose, view.frame.rgb));
    noise_ms_.push_back(ms_since(image_start));
  }
  for (const RgbdFrame& frame : stereo_.process(t, std::move(images), depth_prior_)) {
    const auto integrate_start = Clock::now();
    fusion_.integrate(frame);
    integrate_ms_.push_back(ms_since(integrate_start));
  }
}

bool ReconstructionSession::maybe_evaluate(double t) {
  const long periods = periods_at(t, config_.metrics_period);
  if (periods <= evaluations_) return false;
  evaluations_ = periods;
  evaluate(t);
  return true;
}

void ReconstructionSession::evaluate(double t) {
  const auto extract_start = Clock::now();
  model_ = fusion_.extract_mesh();
  extract_ms_.push_back(ms_since(extract_start));

  history_.push_back({.time = t,
                      .frames = fusion_.frames_integrated(),
                      .metrics = score(model_)});
}

ReconMetrics ReconstructionSession::score(const LabelledMesh& mesh) const {
  return evaluate_reconstruction(mesh, observable_surface_, observable_gt_, metrics_config_);
}

const LabelledMesh& ReconstructionSession::refresh_model() {
  model_ = fusion_.extract_mesh();
  return model_;
}

nlohmann::json ReconstructionSession::finish(const std::filesystem::path& out_dir) {
  if (history_.empty() || history_.back().frames != fusion_.frames_integrated()) evaluate(last_time_);
  std::filesystem::create_directories(out_dir);

  write_ply(model_, out_dir / "mesh.ply");
  // Texture baked into 5 cm triangles, as the renderer colours the scene.
  const LabelledMesh textured_scene = scene_.textured_mesh(0.05);
  write_ply(textured_scene, out_dir / "scene.ply");
  write_samples_ply((out_dir / "observable_gt.ply").string(), observable_gt_, scene_.mesh().object_names);

  const std::filesystem::path csv_path = out_dir / "recon_metrics.csv";
  std::ofstream csv(csv_path);
  if (!csv) throw std::runtime_error(csv_path.string() + ": cannot open for writing");
  csv << "t,frames,accuracy_m,completeness_m,chamfer_m,precision_5cm,recall_5cm,f_score_5cm,"
         "precision_2cm,recall_2cm,f_score_2cm,model_area_m2,floater_area_m2,floater_fraction";
  for (const Region& region : scene_.regions()) {
    csv << ',' << region.name << "_recall_5cm," << region.name << "_floater_area_m2";
  }
  csv << '\n';
  for (const ReconstructionSample& s : history_) {
    const ReconMetrics& m = s.metrics;
    csv << s.time << ',' << s.frames << ',' << csv_number(m.accuracy) << ',' << csv_number(m.completeness)
        << ',' << csv_number(m.chamfer) << ',' << m.at_5cm.precision << ',' << m.at_5cm.recall << ','
        << m.at_5cm.fscore << ',' << m.at_2cm.precision << ',' << m.at_2cm.recall << ','
        << m.at_2cm.fscore << ',' << m.floaters.model_area_m2 << ',' << m.floaters.floater_area_m2 << ','
        << m.floaters.floater_fraction;
    for (const RegionMetrics& r : m.regions) csv << ',' << r.recall_5cm << ',' << r.floaters.floater_area_m2;
    csv << '\n';
  }
  csv.close();
  if (!csv) throw std::runtime_error(csv_path.string() + ": write failed");

  write_pictures(out_dir, "scene", &tracer_, picture_poses_);
  write_mesh_pictures(out_dir, "model", model_, picture_poses_);
  // The model coloured by its distance to the truth (floaters red), and the truth by its distance
  // to the model (what was missed red).
  write_mesh_pictures(out_dir, "model_error", coloured_by_distance(model_, observable_surface_, kErrorFullScale),
                      picture_poses_);
  write_mesh_pictures(out_dir, "scene_error", coloured_by_distance(textured_scene, model_, kErrorFullScale),
                      picture_poses_);

  nlohmann::json summary = metrics_summary(history_.back().metrics);
  summary.update({{"mode", stereo() ? "rgb_stereo" : "depth"},
          {"frames", fusion_.frames_integrated()},
          {"occluded_depth_fraction", fusion_.depth_samples() ? double(fusion_.occluded_samples()) / double(fusion_.depth_samples()) : 0.0},
          {"evaluations", history_.size()},
          {"observable_gt_points", observable_gt_.size()},
          {"render_ms_median", median(render_ms_)},
          {"noise_ms_median", median(noise_ms_)},
          {"integrate_ms_median", median(integrate_ms_)},
          {"extract_ms_median", median(extract_ms_)}});
  if (stereo()) {
    const StereoStatistics& st = stereo_.statistics();
    const double frame_pixels = double(config_.width) * double(config_.height) * double(st.references_fused);
    auto pixel_fraction = [&](long pixels) { return st.references_fused ? double(pixels) / frame_pixels : 0.0; };
    summary["stereo"] = {
        {"images", st.images},
        {"keyframes", st.keyframes},
        {"depth_frames", st.references_fused},
        {"model_prior_frames", st.model_priors},
        {"pairs_matched", st.pairs_matched},
        {"depth_pixel_fraction", pixel_fraction(st.pixels_with_depth)},
        {"inconsistent_pixel_fraction", pixel_fraction(st.pixels_inconsistent)},
        {"grazing_pixel_fraction", pixel_fraction(st.pixels_grazing)},
        {"unsupported_pixel_fraction", pixel_fraction(st.pixels_unsupported)},
        {"match_ms_median", median(stereo_.match_ms())}};
  }
  return summary;
}

}  // namespace stealthcov::recon
