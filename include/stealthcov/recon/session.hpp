#pragma once
// Live reconstruction during a run: every capture period each drone's camera view of the scene is
// rendered and turned into depth, either the rendered depth with sensor noise (mode depth) or
// stereo depth from the rendered images alone (mode rgb_stereo, stereo.hpp), and fused; every
// metrics period the fused mesh is scored against the part of the ground truth that cameras in the
// flight field can see.
#include <cstdint>
#include <filesystem>
#include <functional>
#include <vector>

#include <Eigen/Geometry>
#include <nlohmann/json.hpp>

#include "stealthcov/core/grid.hpp"
#include "stealthcov/core/safety.hpp"
#include "stealthcov/core/swarm.hpp"
#include "stealthcov/recon/depth_noise.hpp"
#include "stealthcov/recon/fusion.hpp"
#include "stealthcov/recon/metrics.hpp"
#include "stealthcov/recon/renderer.hpp"
#include "stealthcov/recon/scene.hpp"
#include "stealthcov/recon/stereo.hpp"

namespace stealthcov::recon {

// Where the fused depth comes from: the renderer's depth with depth-sensor noise, or stereo
// matching of the renderer's images (the renderer's depth then goes to the scorer only).
enum class ReconstructionMode { depth, rgb_stereo };

struct ReconstructionConfig {
  bool enabled = false;
  ReconstructionMode mode = ReconstructionMode::depth;
  std::filesystem::path scene;  // scene YAML (.yaml/.yml) or any mesh file Open3D reads
  SceneMaterials materials = SceneMaterials::textured;  // flat_furniture: scene YAML only
  double capture_period = 1.0;  // seconds between captures (every drone once per capture)
  int width = 320;
  int height = 240;
  double hfov_deg = 87.0;
  DepthNoiseMode noise = DepthNoiseMode::nguyen2012;  // mode depth
  std::uint64_t noise_seed = 0;  // seeds the depth noise (mode depth) or the image noise (rgb_stereo)
  // Mode rgb_stereo; its image.seed is noise_seed and its depth_range.max_depth fusion.depth_max.
  StereoConfig stereo;
  FusionConfig fusion;
  double metrics_period = 60.0;       // seconds between evaluations; the end of the run is always one
  double observable_spacing = 0.5;    // metres between the viewpoints of the lattice over P
  double observable_max_range = 4.0;  // metres from a viewpoint to an observable sample
  // Surface samples per m² for the metrics. A quarter of the 10 000/m² (1 cm spacing) of
  // MetricsConfig: 2 cm spacing, still finer than the 5 cm and 2 cm thresholds' scale, and the
  // evaluations over time stay at a fraction of the run's cost.
  double sample_density = 2500.0;
};

// What a session runs with: config.stereo with the values it shares with the rest of the
// configuration, and config.fusion with the rules that apply to the mode (session.cpp).
StereoConfig stereo_config(const ReconstructionConfig& config);
FusionConfig fusion_config(const ReconstructionConfig& config);

// One evaluation of the fused model.
struct ReconstructionSample {
  double time = 0;
  std::size_t frames = 0;
  ReconMetrics metrics;
};

// The figures of one evaluation as summary.json's `reconstruction` holds them: F-scores, precision,
// recall, accuracy, completeness, Chamfer, floaters, per object and per region (NaN as null).
nlohmann::json metrics_summary(const ReconMetrics& metrics);

// Not copyable or movable: the tracer and renderer keep the scene's address.
class ReconstructionSession {
 public:
  // flight.flight_lo/hi is P, the box of the observability viewpoints, and flight.pitch_min/max
  // the gimbal limits that bound what a camera there can look at; the pictures aim at the centre
  // of region (Q). Loads the scene and computes the observable ground truth: every surface sample
  // some viewpoint sees, whatever its height, on the scored objects; and the observable surface,
  // every object's triangles that hold such a sample.
  ReconstructionSession(const ReconstructionConfig& config, const core::SafetyParams& flight,
                        const core::GridSpec& region);
  ReconstructionSession(const ReconstructionSession&) = delete;
  ReconstructionSession& operator=(const ReconstructionSession&) = delete;

  // Captures every drone's view when t reaches the next multiple of the capture period (t is the
  // time of the poses in swarm). Returns whether it captured.
  bool maybe_capture(double t, const core::Swarm& swarm);
  // Where set (before the first capture), gets each capture's rendered colour views, one per
  // drone in drone order, with the capture's time, on the thread that captures.
  using ImageObserver = std::function<void(double t, const std::vector<CapturedView>& views)>;
  void set_image_observer(ImageObserver observer) { image_observer_ = std::move(observer); }
  bool stereo() const { return config_.mode == ReconstructionMode::rgb_stereo; }
  // Scores the model when t reaches the next multiple of the metrics period.
  bool maybe_evaluate(double t);

  // Evaluates once more (unless nothing was fused since the last evaluation) and writes into
  // out_dir: mesh.ply, scene.ply, observable_gt.ply, recon_metrics.csv, and from the same three
  // viewpoints model_view{0,1,2}.png, scene_view{0,1,2}.png, model_error_view{0,1,2}.png (the model
  // coloured by distance to the truth, red from 5 cm) and scene_error_view{0,1,2}.png (the truth by
  // distance to the model). Returns the summary of the final evaluation and the timings.
  nlohmann::json finish(const std::filesystem::path& out_dir);

  // The mesh of the last evaluation (empty before the first) and every evaluation so far.
  const LabelledMesh& model() const { return model_; }
  // Extracts the model from the volume now, without scoring it (a live display wants it more often
  // than the metrics period); the next evaluation replaces it as usual.
  const LabelledMesh& refresh_model();
  const std::vector<ReconstructionSample>& history() const { return history_; }
  // What an operator model may look at: the live volume, the scene and its observable part.
  const TsdfFusion& fusion() const { return fusion_; }
  const Scene& scene() const { return scene_; }
  const SurfaceSamples& observable_ground_truth() const { return observable_gt_; }
  // The scene's triangles some viewpoint in P sees: what a model surface is measured against.
  const LabelledMesh& observable_surface() const { return observable_surface_; }
  // Scores a mesh as every evaluation scores the model: recall against the observable ground
  // truth, accuracy and floaters against the observable surface.
  ReconMetrics score(const LabelledMesh& mesh) const;
  const ReconstructionConfig& config() const { return config_; }

 private:
  void evaluate(double t);
  void capture_depth(const core::Swarm& swarm);
  void capture_stereo(double t, const core::Swarm& swarm);
  // Keeps drone i's rendered view for the image observer, if there is one.
  void keep_view(Index drone, const RgbdFrame& view);

  ReconstructionConfig config_;
  MetricsConfig metrics_config_;
  Scene scene_;
  RayTracer tracer_;
  Renderer renderer_;
  DepthNoise noise_;
  TsdfFusion fusion_;
  SurfaceSamples observable_gt_;     // on the scored objects: the reference of recall
  LabelledMesh observable_surface_;  // on every object: the reference of accuracy and floaters
  RgbdFrame noisy_frame_;  // reused by every noised capture
  ImageFormation image_formation_;
  StereoPipeline stereo_;
  ModelDepthPrior depth_prior_;  // casts rays into fusion_
  LabelledMesh model_;     // the mesh of the last evaluation
  std::vector<CameraPose> picture_poses_;
  ImageObserver image_observer_;
  std::vector<CapturedView> views_;  // of the current capture, for image_observer_
  long captures_ = 0;      // capture periods passed
  long evaluations_ = 0;   // metrics periods passed
  double last_time_ = 0;
  std::vector<ReconstructionSample> history_;
  std::vector<double> render_ms_, noise_ms_, integrate_ms_, extract_ms_;
};

}  // namespace stealthcov::recon
