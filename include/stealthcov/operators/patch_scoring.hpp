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
  double patch_size = 0.4;        // m
  double saturation_weight = 30;  // frames: a surface seen this often counts as well known
};

// No ground truth: the model's own surface split into patches, each scored by how often the
// volume saw it, badness = 1 / (1 + w̄ / saturation_weight) with w̄ the area-weighted mean TSDF
// weight at its triangles. A hole has no triangles, so this operator cannot see it.
PatchScorer confidence_scorer(const recon::ReconstructionSession& session, const ConfidenceScoring& scoring = {});

}  // namespace stealthcov::operators
