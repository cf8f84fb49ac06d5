#pragma once
// How the operator models judge the live model, patch by patch.
#include "stealthcov/operators/patch_operator.hpp"
#include "stealthcov/recon/session.hpp"

namespace stealthcov::operators {

struct OracleScoring {
  double patch_size = 0.4;  // m, edge of the patch lattice
  double threshold = 0.05;  // m: local recall and precision at this distance
};

// The stand-in for a person's eyes: the observable ground truth split into patches, each scored
// 1 − F(local precision, local recall) of the current model at `threshold`. Local recall is over
// the patch's ground-truth samples; local precision over the model's vertices in the patch's cube.
// Extracts the model from the session's volume at every call.
PatchScorer oracle_scorer(const recon::ReconstructionSession& session, const OracleScoring& scoring = {});

struct ConfidenceScoring {
  double patch_size = 0.4;          // m
  double saturation_weight = 30;    // frames: a surface fused from this many is fully supported
  double probe_spacing = 0.1;       // m: each patch is tested against the views once per cube of this edge
  double depth_tolerance = 0.05;    // m, plus
  double relative_tolerance = 0.03; // this fraction of the depth: a view's depth this close confirms a probe
  double full_spread = 0.134;       // 1 − |mean viewing direction| at which the spread cue is 0 (1 − cos 30°)
  double fragment_area = 0.25;      // m²: connected pieces of model smaller than this look like floaters
};

// Why the confidence model finds a patch bad, each cue in [0, 1], 0 = no sign of trouble.
struct PatchConfidence {
  ScoredPatch patch;    // badness = 1 − Π (1 − cue): each cue an independent reason to distrust it
  double support = 1;     // 1 − w̄ / saturation_weight, clamped, w̄ its area-weighted mean TSDF weight
  double free_space = 0;  // of the views whose rays reached it, the fraction that saw farther through it
  double spread = 1;      // 1 − (1 − |mean direction to the confirming cameras|) / full_spread, clamped
  double fragment = 0;    // 1 − (area of its connected piece of model) / fragment_area, clamped
};

// The judgement of a person who watches the live model and knows how it was made, without the
// truth: the model's own surface split into patches (from its triangles; a hole has none, so this
// model cannot see holes), each probed against the fused views the volume keeps
// (TsdfFusion::views): a view whose depth at a probe is within the tolerance confirms it from that
// direction; one whose depth is farther, at all four samples around the probe, looked through it
// (free space where the model has surface: a wrong match that no later view repeated). Needs
// nothing but the volume, so it cannot use the scene's truth. Stereo's artefacts show as floaters
// (free space, small fragments) and as surfaces confirmed only from one direction.
std::vector<PatchConfidence> judge_model(const recon::TsdfFusion& fusion, const ConfidenceScoring& scoring = {});

// judge_model's patches at every call.
PatchScorer confidence_scorer(const recon::TsdfFusion& fusion, const ConfidenceScoring& scoring = {});

}  // namespace stealthcov::operators
