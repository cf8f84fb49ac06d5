#pragma once
// Everything of the controller library: the QP solver, the math core (SPEC sections 1–7) and the
// simulator loop (SPEC section 8). Link stealthcov::sim (it brings core and qp).
#include "stealthcov/fwd.hpp"

#include "stealthcov/qp/goldfarb_idnani.hpp"
#include "stealthcov/qp/qp_problem.hpp"

#include "stealthcov/core/controller.hpp"
#include "stealthcov/core/coverage.hpp"
#include "stealthcov/core/geometry.hpp"
#include "stealthcov/core/grid.hpp"
#include "stealthcov/core/importance.hpp"
#include "stealthcov/core/importance_map.hpp"
#include "stealthcov/core/safety.hpp"
#include "stealthcov/core/sensing.hpp"
#include "stealthcov/core/stealth.hpp"
#include "stealthcov/core/swarm.hpp"

#include "stealthcov/sim/operator_input.hpp"
#include "stealthcov/sim/simulation.hpp"
